<!-- Change Clock: a clock face with one hand (a 12 cm deep lever) on a hinge about the face's normal; the robot
     pushes the hand round from 12 o'clock to 2 o'clock. "object_base" is the clock's base:
     a change of base pose (Δs) moves it. -->
<mujoco model="change_clock">
  <compiler angle="radian"/>
  <include file="panda_arm.xml"/>
  <option timestep="0.01" gravity="0 0 0" iterations="1" ls_iterations="16" solver="Newton"
          integrator="Euler" cone="pyramidal"/>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <body name="object_base" pos="0.55 0 0.35">
      <geom name="clock_face" type="box" size="0.01 0.15 0.15" rgba="0.95 0.95 0.85 1"
            contype="0" conaffinity="0"/>
      <geom name="clock_stand" type="box" pos="0.02 0 -0.2" size="0.04 0.08 0.05" rgba="0.4 0.3 0.2 1"
            contype="0" conaffinity="0"/>
      <body name="clock_hand" pos="-0.02 0 0">
        <joint name="hand_hinge" type="hinge" axis="1 0 0" damping="0.3" armature="0.02"/>
        <geom name="clock_hand" type="box" pos="-0.05 0 0.05" size="0.06 0.008 0.07" mass="0.15"
              rgba="0.1 0.1 0.1 1" contype="0" conaffinity="0" condim="1"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <pair geom1="fingertip" geom2="clock_hand" condim="1"/>
  </contact>
</mujoco>
