<!--
  glasstwin robot: two stacked hands on a turret that rides a linear track (layouts/inline.yaml).
  The carriage slides along the world x axis (joint travel); an inline recipe with one hand uses this model
  without hand 1 (the compiler removes hand1 and its actuators and sensors).

  The cell binds to this model by name (docs/assets.md states the contract):
    bodies   robot_base, carriage, turret, handH (mount, turned by the recipe's hand yaw), handH_lifter, handH_fork for H = 0, 1
    joints   travel (slide along x), theta (hinge about z), handH_lift (slide along z), handH_extend (slide along the mount's x)
    geoms    handH_tine0..1 (box), handH_bridge (box), handH_pad0..3 (sphere), handH_guide0..7 (capsule)
    sites    handH_center (glass centre on the fork), handH_presence_site (the glass sensor, looking up)
    actuators  <joint> (position servo) and <joint>_vel (velocity servo) for every joint
    sensors  handH_presence (rangefinder), <joint>_pos (jointpos), <joint>_vel (jointvel)
  The compiler places the hand, the fork's home, the tines, pads and guide pins and sets joint and control
  ranges from the recipe (glass size, guide pin clearance, stroke, stage height); masses, inertias,
  armature, damping, gains and meshes are the model's. Units: metres, kilograms, radians.
  Collision geoms touch glass (the compiler gives them the cell's contact parameters); visual geoms
  (class "visual") have no contact and no mass.
-->
<mujoco model="glasstwin_inline_track">
  <compiler angle="radian" autolimits="true" meshdir="../meshes"/>
  <asset>
    <mesh name="track_rail" file="track_rail.obj" scale="8 1 1"/>
    <mesh name="carriage" file="carriage.obj"/>
    <mesh name="turret" file="turret.obj"/>
    <mesh name="hand_link" file="hand_link.obj"/>
    <mesh name="fork_tine" file="fork_tine.obj" scale="1.8 1 1"/>
    <material name="robot_mat" rgba="0.78 0.78 0.8 1" specular="0.4"/>
    <material name="robot_dark_mat" rgba="0.36 0.38 0.42 1"/>
    <material name="pad_mat" rgba="0.15 0.15 0.15 1"/>
    <material name="pin_mat" rgba="0.9 0.3 0.2 1"/>
  </asset>
  <default>
    <default class="visual">
      <geom type="mesh" contype="0" conaffinity="0" group="2" density="0"/>
    </default>
    <default class="inertial">
      <geom contype="0" conaffinity="0" group="3"/>
    </default>
  </default>
  <worldbody>
    <body name="robot_base" gravcomp="1">
      <geom name="track" class="visual" mesh="track_rail" pos="3.4 0 0" material="robot_dark_mat"/>
      <body name="carriage" gravcomp="1">
        <joint name="travel" type="slide" axis="1 0 0" armature="60" damping="50" range="-0.2 7"/>
        <geom name="carriage_box" class="inertial" type="box" size="0.45 0.45 0.05" pos="0 0 0.45" mass="80"/>
        <geom name="carriage_shell" class="visual" mesh="carriage" material="robot_mat"/>
        <body name="turret" pos="0 0 0.4" gravcomp="1">
          <joint name="theta" type="hinge" axis="0 0 1" armature="40" damping="50"/>
          <geom name="turret_column" class="inertial" type="cylinder" size="0.3 0.25" pos="0 0 0.25" mass="60"/>
          <geom name="turret_shell" class="visual" mesh="turret" material="robot_mat"/>
          <body name="hand0" gravcomp="1">
            <body name="hand0_lifter" pos="0 0 0.48" gravcomp="1">
              <joint name="hand0_lift" type="slide" axis="0 0 1" armature="20" damping="20" range="-0.1 0.1"/>
              <geom name="hand0_shoulder" class="inertial" type="box" size="0.12 0.12 0.02" pos="0.3 0 -0.04" mass="8"/>
              <geom name="hand0_link" class="visual" mesh="hand_link" material="robot_dark_mat"/>
              <body name="hand0_fork" pos="1.35 0 0" gravcomp="1">
                <joint name="hand0_extend" type="slide" axis="1 0 0" armature="20" damping="20" range="-0.02 2.5"/>
                <geom name="hand0_tine0" type="box" size="0.9 0.03 0.005" pos="0 -0.34 -0.016" mass="3" material="robot_mat" group="3"/>
                <geom name="hand0_tine1" type="box" size="0.9 0.03 0.005" pos="0 0.34 -0.016" mass="3" material="robot_mat" group="3"/>
                <geom name="hand0_tine0_shell" class="visual" mesh="fork_tine" pos="0 -0.34 -0.016" material="robot_mat"/>
                <geom name="hand0_tine1_shell" class="visual" mesh="fork_tine" pos="0 0.34 -0.016" material="robot_mat"/>
                <geom name="hand0_bridge" type="box" size="0.03 0.37 0.005" pos="-0.9 0 -0.016" mass="2" material="robot_dark_mat" contype="0" conaffinity="0"/>
                <geom name="hand0_pad0" type="sphere" size="0.008" pos="-0.7 -0.34 -0.008" mass="0.05" material="pad_mat"/>
                <geom name="hand0_pad1" type="sphere" size="0.008" pos="-0.7 0.34 -0.008" mass="0.05" material="pad_mat"/>
                <geom name="hand0_pad2" type="sphere" size="0.008" pos="0.7 -0.34 -0.008" mass="0.05" material="pad_mat"/>
                <geom name="hand0_pad3" type="sphere" size="0.008" pos="0.7 0.34 -0.008" mass="0.05" material="pad_mat"/>
                <geom name="hand0_guide0" type="capsule" size="0.006" fromto="-1.014 -0.34 -0.012 -1.014 -0.34 0.006" mass="0.02" material="pin_mat"/>
                <geom name="hand0_guide1" type="capsule" size="0.006" fromto="-1.014 0.34 -0.012 -1.014 0.34 0.006" mass="0.02" material="pin_mat"/>
                <geom name="hand0_guide2" type="capsule" size="0.006" fromto="1.014 -0.34 -0.012 1.014 -0.34 0.006" mass="0.02" material="pin_mat"/>
                <geom name="hand0_guide3" type="capsule" size="0.006" fromto="1.014 0.34 -0.012 1.014 0.34 0.006" mass="0.02" material="pin_mat"/>
                <geom name="hand0_guide4" type="capsule" size="0.006" fromto="-0.6 -0.864 -0.012 -0.6 -0.864 0.006" mass="0.02" material="pin_mat"/>
                <geom name="hand0_guide5" type="capsule" size="0.006" fromto="-0.6 0.864 -0.012 -0.6 0.864 0.006" mass="0.02" material="pin_mat"/>
                <geom name="hand0_guide6" type="capsule" size="0.006" fromto="0.6 -0.864 -0.012 0.6 -0.864 0.006" mass="0.02" material="pin_mat"/>
                <geom name="hand0_guide7" type="capsule" size="0.006" fromto="0.6 0.864 -0.012 0.6 0.864 0.006" mass="0.02" material="pin_mat"/>
                <site name="hand0_presence_site" pos="0 0 -0.02" size="0.02" rgba="1 1 0 0.6"/>
                <site name="hand0_center" pos="0 0 0" size="0.01" rgba="0 0 0 0"/>
              </body>
            </body>
          </body>
          <body name="hand1" gravcomp="1">
            <body name="hand1_lifter" pos="0 0 0.68" gravcomp="1">
              <joint name="hand1_lift" type="slide" axis="0 0 1" armature="20" damping="20" range="-0.1 0.1"/>
              <geom name="hand1_shoulder" class="inertial" type="box" size="0.12 0.12 0.02" pos="0.3 0 -0.04" mass="8"/>
              <geom name="hand1_link" class="visual" mesh="hand_link" material="robot_dark_mat"/>
              <body name="hand1_fork" pos="1.35 0 0" gravcomp="1">
                <joint name="hand1_extend" type="slide" axis="1 0 0" armature="20" damping="20" range="-0.02 2.5"/>
                <geom name="hand1_tine0" type="box" size="0.9 0.03 0.005" pos="0 -0.34 -0.016" mass="3" material="robot_mat" group="3"/>
                <geom name="hand1_tine1" type="box" size="0.9 0.03 0.005" pos="0 0.34 -0.016" mass="3" material="robot_mat" group="3"/>
                <geom name="hand1_tine0_shell" class="visual" mesh="fork_tine" pos="0 -0.34 -0.016" material="robot_mat"/>
                <geom name="hand1_tine1_shell" class="visual" mesh="fork_tine" pos="0 0.34 -0.016" material="robot_mat"/>
                <geom name="hand1_bridge" type="box" size="0.03 0.37 0.005" pos="-0.9 0 -0.016" mass="2" material="robot_dark_mat" contype="0" conaffinity="0"/>
                <geom name="hand1_pad0" type="sphere" size="0.008" pos="-0.7 -0.34 -0.008" mass="0.05" material="pad_mat"/>
                <geom name="hand1_pad1" type="sphere" size="0.008" pos="-0.7 0.34 -0.008" mass="0.05" material="pad_mat"/>
                <geom name="hand1_pad2" type="sphere" size="0.008" pos="0.7 -0.34 -0.008" mass="0.05" material="pad_mat"/>
                <geom name="hand1_pad3" type="sphere" size="0.008" pos="0.7 0.34 -0.008" mass="0.05" material="pad_mat"/>
                <geom name="hand1_guide0" type="capsule" size="0.006" fromto="-1.014 -0.34 -0.012 -1.014 -0.34 0.006" mass="0.02" material="pin_mat"/>
                <geom name="hand1_guide1" type="capsule" size="0.006" fromto="-1.014 0.34 -0.012 -1.014 0.34 0.006" mass="0.02" material="pin_mat"/>
                <geom name="hand1_guide2" type="capsule" size="0.006" fromto="1.014 -0.34 -0.012 1.014 -0.34 0.006" mass="0.02" material="pin_mat"/>
                <geom name="hand1_guide3" type="capsule" size="0.006" fromto="1.014 0.34 -0.012 1.014 0.34 0.006" mass="0.02" material="pin_mat"/>
                <geom name="hand1_guide4" type="capsule" size="0.006" fromto="-0.6 -0.864 -0.012 -0.6 -0.864 0.006" mass="0.02" material="pin_mat"/>
                <geom name="hand1_guide5" type="capsule" size="0.006" fromto="-0.6 0.864 -0.012 -0.6 0.864 0.006" mass="0.02" material="pin_mat"/>
                <geom name="hand1_guide6" type="capsule" size="0.006" fromto="0.6 -0.864 -0.012 0.6 -0.864 0.006" mass="0.02" material="pin_mat"/>
                <geom name="hand1_guide7" type="capsule" size="0.006" fromto="0.6 0.864 -0.012 0.6 0.864 0.006" mass="0.02" material="pin_mat"/>
                <site name="hand1_presence_site" pos="0 0 -0.02" size="0.02" rgba="1 1 0 0.6"/>
                <site name="hand1_center" pos="0 0 0" size="0.01" rgba="0 0 0 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <!-- force = kp (q_ref - q) + kv (qd_ref - qd): position and velocity servos follow the planned profiles. -->
  <actuator>
    <position name="travel" joint="travel" kp="60000"/>
    <position name="theta" joint="theta" kp="60000"/>
    <position name="hand0_lift" joint="hand0_lift" kp="40000"/>
    <position name="hand0_extend" joint="hand0_extend" kp="40000"/>
    <position name="hand1_lift" joint="hand1_lift" kp="40000"/>
    <position name="hand1_extend" joint="hand1_extend" kp="40000"/>
    <velocity name="travel_vel" joint="travel" kv="3000"/>
    <velocity name="theta_vel" joint="theta" kv="3000"/>
    <velocity name="hand0_lift_vel" joint="hand0_lift" kv="2000"/>
    <velocity name="hand0_extend_vel" joint="hand0_extend" kv="2000"/>
    <velocity name="hand1_lift_vel" joint="hand1_lift" kv="2000"/>
    <velocity name="hand1_extend_vel" joint="hand1_extend" kv="2000"/>
  </actuator>
  <sensor>
    <rangefinder name="hand0_presence" site="hand0_presence_site" cutoff="0.1"/>
    <rangefinder name="hand1_presence" site="hand1_presence_site" cutoff="0.1"/>
    <jointpos name="travel_pos" joint="travel"/>
    <jointvel name="travel_vel" joint="travel"/>
    <jointpos name="theta_pos" joint="theta"/>
    <jointvel name="theta_vel" joint="theta"/>
    <jointpos name="hand0_lift_pos" joint="hand0_lift"/>
    <jointvel name="hand0_lift_vel" joint="hand0_lift"/>
    <jointpos name="hand0_extend_pos" joint="hand0_extend"/>
    <jointvel name="hand0_extend_vel" joint="hand0_extend"/>
    <jointpos name="hand1_lift_pos" joint="hand1_lift"/>
    <jointvel name="hand1_lift_vel" joint="hand1_lift"/>
    <jointpos name="hand1_extend_pos" joint="hand1_extend"/>
    <jointvel name="hand1_extend_vel" joint="hand1_extend"/>
  </sensor>
</mujoco>
