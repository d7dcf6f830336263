<!-- Open Door: a door panel on a vertical hinge in a frame, with a handle; the door swings
     away from the robot, which pushes it open near the handle. "object_base" is the frame:
     a change of base pose (Δs) moves it. -->
<mujoco model="open_door">
  <compiler angle="radian"/>
  <include file="panda_arm.xml"/>
  <option timestep="0.01" gravity="0 0 0" iterations="1" ls_iterations="16" solver="Newton"
          integrator="Euler" cone="pyramidal"/>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <body name="object_base" pos="0.5 0 0.3">
      <geom name="frame_left" type="box" pos="0 0.28 0" size="0.03 0.02 0.33" rgba="0.5 0.35 0.2 1"
            contype="0" conaffinity="0"/>
      <geom name="frame_right" type="box" pos="0 -0.28 0" size="0.03 0.02 0.33" rgba="0.5 0.35 0.2 1"
            contype="0" conaffinity="0"/>
      <geom name="frame_top" type="box" pos="0 0 0.33" size="0.03 0.3 0.02" rgba="0.5 0.35 0.2 1"
            contype="0" conaffinity="0"/>
      <body name="door" pos="0 0.25 0">
        <joint name="door_hinge" type="hinge" axis="0 0 1" range="0 1.5708" limited="true"
               damping="4" armature="0.01"/>
        <geom name="door_panel" type="box" pos="0 -0.25 0" size="0.015 0.25 0.3" mass="2"
              rgba="0.75 0.6 0.4 1" contype="0" conaffinity="0" condim="1"/>
        <geom name="door_handle" type="capsule" fromto="-0.035 -0.44 -0.05 -0.035 -0.44 0.05" size="0.01"
              mass="0.05" rgba="0.7 0.7 0.7 1" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <pair geom1="fingertip" geom2="door_panel" condim="1"/>
  </contact>
</mujoco>
