<!--
  An example of a robot model from outside glasstwin: the (fictional) Kestrel GT-2, a two-hand stacked
  glass transfer robot with a lower, wider base, a taller column, a longer arm link, its own meshes
  (meshes/kestrel_*.obj, written by scripts/make_meshes.py) and its own dynamics: a heavier turret and
  heavier forks (plain box tines, no tine mesh) on softer servos, so the physics measures longer motions
  than the shipped robot's (docs/benchmarks.md). layouts/examples/kestrel.yaml uses it through
  robot.model; docs/assets.md explains each name below.

  Contract (the names glasstwin binds to; H = 0, 1):
    bodies   robot_base, turret, handH, handH_lifter, handH_fork
    joints   theta (hinge about z, in turret), handH_lift (slide along z, in handH_lifter),
             handH_extend (slide along x, in handH_fork)
    geoms    handH_tine0..1 (box), handH_bridge (box), handH_pad0..3 (sphere), handH_guide0..7 (capsule)
    sites    handH_center, handH_presence_site
    actuators  <joint> (position servo), <joint>_vel (velocity servo)
    sensors  handH_presence (rangefinder on handH_presence_site), <joint>_pos, <joint>_vel
-->
<mujoco model="kestrel_gt2">
  <compiler angle="radian" autolimits="true" meshdir="meshes"/>
  <asset>
    <mesh name="kestrel_base" file="kestrel_base.obj"/>
    <mesh name="kestrel_column" file="kestrel_column.obj"/>
    <mesh name="kestrel_arm" file="kestrel_arm.obj"/>
    <material name="robot_mat" rgba="0.93 0.93 0.91 1" specular="0.5"/>
    <material name="robot_dark_mat" rgba="0.2 0.22 0.25 1"/>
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
      <geom name="kestrel_base" class="visual" mesh="kestrel_base" material="robot_dark_mat"/>
      <body name="turret" pos="0 0 0.3" gravcomp="1">
        <joint name="theta" type="hinge" axis="0 0 1" armature="55" damping="60"/>
        <geom name="turret_column" class="inertial" type="cylinder" size="0.34 0.35" pos="0 0 0.35" mass="85"/>
        <geom name="kestrel_column" class="visual" mesh="kestrel_column" material="robot_mat"/>
        <body name="hand0" gravcomp="1">
          <body name="hand0_lifter" pos="0 0 0.48" gravcomp="1">
            <joint name="hand0_lift" type="slide" axis="0 0 1" armature="25" damping="25" range="-0.1 0.1"/>
            <geom name="hand0_shoulder" class="inertial" type="box" size="0.2 0.08 0.035" pos="0.3 0 -0.055" mass="11"/>
            <geom name="hand0_link" class="visual" mesh="kestrel_arm" material="robot_dark_mat"/>
            <body name="hand0_fork" pos="1.35 0 0" gravcomp="1">
              <joint name="hand0_extend" type="slide" axis="1 0 0" armature="25" damping="25" range="-0.02 2.5"/>
              <geom name="hand0_tine0" type="box" size="0.9 0.035 0.006" pos="0 -0.34 -0.016" mass="3.5" material="robot_dark_mat"/>
              <geom name="hand0_tine1" type="box" size="0.9 0.035 0.006" pos="0 0.34 -0.016" mass="3.5" material="robot_dark_mat"/>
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
            <joint name="hand1_lift" type="slide" axis="0 0 1" armature="25" damping="25" range="-0.1 0.1"/>
            <geom name="hand1_shoulder" class="inertial" type="box" size="0.2 0.08 0.035" pos="0.3 0 -0.055" mass="11"/>
            <geom name="hand1_link" class="visual" mesh="kestrel_arm" material="robot_dark_mat"/>
            <body name="hand1_fork" pos="1.35 0 0" gravcomp="1">
              <joint name="hand1_extend" type="slide" axis="1 0 0" armature="25" damping="25" range="-0.02 2.5"/>
              <geom name="hand1_tine0" type="box" size="0.9 0.035 0.006" pos="0 -0.34 -0.016" mass="3.5" material="robot_dark_mat"/>
              <geom name="hand1_tine1" type="box" size="0.9 0.035 0.006" pos="0 0.34 -0.016" mass="3.5" material="robot_dark_mat"/>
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
  </worldbody>
  <actuator>
    <position name="theta" joint="theta" kp="20000"/>
    <position name="hand0_lift" joint="hand0_lift" kp="12000"/>
    <position name="hand0_extend" joint="hand0_extend" kp="12000"/>
    <position name="hand1_lift" joint="hand1_lift" kp="12000"/>
    <position name="hand1_extend" joint="hand1_extend" kp="12000"/>
    <velocity name="theta_vel" joint="theta" kv="1500"/>
    <velocity name="hand0_lift_vel" joint="hand0_lift" kv="800"/>
    <velocity name="hand0_extend_vel" joint="hand0_extend" kv="800"/>
    <velocity name="hand1_lift_vel" joint="hand1_lift" kv="800"/>
    <velocity name="hand1_extend_vel" joint="hand1_extend" kv="800"/>
  </actuator>
  <sensor>
    <rangefinder name="hand0_presence" site="hand0_presence_site" cutoff="0.1"/>
    <rangefinder name="hand1_presence" site="hand1_presence_site" cutoff="0.1"/>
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
