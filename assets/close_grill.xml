<!-- Close Grill: a grill whose lid (hinge at its back edge) is open; the robot pushes it shut.
     The body "object_base" is the object's base: a change of base pose (Δs) moves it. -->
<mujoco model="close_grill">
  <compiler angle="radian"/>
  <include file="panda_arm.xml"/>
  <option timestep="0.01" gravity="0 0 0" iterations="1" ls_iterations="16" solver="Newton"
          integrator="Euler" cone="pyramidal"/>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <body name="object_base" pos="0.55 0 0.15">
      <geom name="grill_body" type="box" size="0.13 0.15 0.06" rgba="0.15 0.15 0.15 1"
            contype="0" conaffinity="0"/>
      <body name="lid" pos="0.13 0 0.07">
        <joint name="lid_hinge" type="hinge" axis="0 1 0" range="0 1.5708" limited="true"
               damping="0.15" armature="0.002"/>
        <geom name="lid" type="box" pos="-0.13 0 0.01" size="0.13 0.15 0.01" mass="0.4"
              rgba="0.6 0.1 0.1 1" contype="0" conaffinity="0" condim="1"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <pair geom1="fingertip" geom2="lid" condim="1"/>
  </contact>
</mujoco>
