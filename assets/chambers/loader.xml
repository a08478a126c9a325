<!--
  glasstwin loader: a stage in a cassette frame where new glass arrives.

  The compiler attaches one copy per station of the recipe, names it after the station (body "stage"
  becomes the station's name; every other name gets the station's name and "_" in front: PC1_pin0,
  PC1_presence_site, PC1_presence), turns it to face the robot (the stage's x axis points away from the
  robot) and sizes it from the recipe: the pedestal and the cassette frame to the stage, the four support pins to the glass,
  their tops at the stage height. Contract (docs/assets.md):
    body    stage
    geoms   pin0..3 (capsule, the glass rests on their tops), pedestal and frame (visual meshes)
    sites   presence_site (the glass sensor, looking up), label
    sensors presence (rangefinder on presence_site)
  Units: metres. Only the pins touch glass; the rest is visual (no contact, no mass).
-->
<mujoco model="glasstwin_loader">
  <compiler angle="radian" meshdir="../meshes"/>
  <asset>
    <mesh name="pedestal" file="stage_pedestal.obj" scale="2.05 1.7 0.78"/>
    <mesh name="frame" file="port_frame.obj" scale="2.35 2.0 1.3"/>
    <material name="stage_mat" rgba="0.62 0.62 0.6 1"/>
    <material name="frame_mat" rgba="0.42 0.43 0.46 1"/>
    <material name="pin_mat" rgba="0.9 0.3 0.2 1"/>
  </asset>
  <default>
    <default class="visual">
      <geom type="mesh" contype="0" conaffinity="0" group="2" density="0"/>
    </default>
  </default>
  <worldbody>
    <body name="stage">
      <geom name="pedestal" class="visual" mesh="pedestal" material="stage_mat"/>
      <geom name="frame" class="visual" mesh="frame" material="frame_mat"/>
      <geom name="pin0" type="capsule" size="0.01" fromto="-0.703 -0.6 0.78 -0.703 -0.6 0.89" material="pin_mat"/>
      <geom name="pin1" type="capsule" size="0.01" fromto="-0.703 0.6 0.78 -0.703 0.6 0.89" material="pin_mat"/>
      <geom name="pin2" type="capsule" size="0.01" fromto="0.703 -0.6 0.78 0.703 -0.6 0.89" material="pin_mat"/>
      <geom name="pin3" type="capsule" size="0.01" fromto="0.703 0.6 0.78 0.703 0.6 0.89" material="pin_mat"/>
      <site name="presence_site" pos="0 0 0.87" size="0.02" rgba="1 1 0 0.6"/>
      <site name="label" pos="0 0 0.92" size="0.01" rgba="0 0 0 0"/>
    </body>
  </worldbody>
  <sensor>
    <rangefinder name="presence" site="presence_site" cutoff="0.1"/>
  </sensor>
</mujoco>
