<!-- Open Drawer: a chest of three drawers on slide joints; the robot hooks its fingertip
     behind the middle drawer's handle bar and pulls it out. "object_base" is the chest:
     a change of base pose (Δs) moves it. -->
<mujoco model="open_drawer">
  <compiler angle="radian"/>
  <include file="panda_arm.xml"/>
  <option timestep="0.01" gravity="0 0 0" iterations="1" ls_iterations="16" solver="Newton"
          integrator="Euler" cone="pyramidal"/>
  <default>
    <default class="drawer">
      <joint type="slide" axis="-1 0 0" range="0 0.25" limited="true" damping="15" armature="0.05"/>
      <geom contype="0" conaffinity="0" rgba="0.6 0.45 0.3 1"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <body name="object_base" pos="0.7 0 0.25" childclass="drawer">
      <geom name="chest" type="box" size="0.2 0.18 0.19" rgba="0.45 0.3 0.2 1"/>
      <body name="drawer_top" pos="0 0 0.12">
        <joint name="drawer_top_slide"/>
        <geom name="drawer_top_front" type="box" pos="-0.205 0 0" size="0.005 0.16 0.05" mass="1"/>
      </body>
      <body name="drawer_middle" pos="0 0 0">
        <joint name="drawer_middle_slide"/>
        <geom name="drawer_middle_front" type="box" pos="-0.205 0 0" size="0.005 0.16 0.05" mass="1"/>
        <geom name="drawer_middle_handle" type="capsule" fromto="-0.29 -0.10 0 -0.29 0.10 0" size="0.01"
              mass="0.05" rgba="0.7 0.7 0.7 1" condim="1"/>
        <geom name="handle_post_left" type="box" pos="-0.25 0.095 0" size="0.04 0.005 0.005" mass="0.01"/>
        <geom name="handle_post_right" type="box" pos="-0.25 -0.095 0" size="0.04 0.005 0.005" mass="0.01"/>
      </body>
      <body name="drawer_bottom" pos="0 0 -0.12">
        <joint name="drawer_bottom_slide"/>
        <geom name="drawer_bottom_front" type="box" pos="-0.205 0 0" size="0.005 0.16 0.05" mass="1"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <pair geom1="fingertip" geom2="drawer_middle_handle" condim="1"/>
  </contact>
</mujoco>
