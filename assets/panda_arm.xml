<!-- A mesh-free, Franka Panda-like 7-joint arm (Panda kinematics, capsule links) with a
     sphere fingertip tool. Only the fingertip collides, through explicit contact pairs
     declared by each scene (condim 1): see ../README.md, "Physics settings". -->
<mujoco model="panda_arm">
  <compiler angle="radian"/>
  <default>
    <default class="arm">
      <joint damping="50" armature="0.2" limited="true"/>
      <geom type="capsule" contype="0" conaffinity="0" rgba="0.92 0.92 0.95 1" group="1"/>
      <position kp="1200" ctrllimited="true" forcelimited="false"/>
      <default class="arm_wrist">
        <joint damping="12" armature="0.05"/>
        <position kp="300"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="panda_link0" childclass="arm">
      <geom name="link0" fromto="0 0 0 0 0 0.25" size="0.07" mass="3"/>
      <body name="panda_link1" pos="0 0 0.333">
        <joint name="panda_joint1" axis="0 0 1" range="-2.8973 2.8973"/>
        <geom name="link1" fromto="0 0 -0.19 0 0 0" size="0.06" mass="4"/>
        <body name="panda_link2" quat="1 -1 0 0">
          <joint name="panda_joint2" axis="0 0 1" range="-1.7628 1.7628"/>
          <geom name="link2" fromto="0 0 0 0 -0.2 0" size="0.06" mass="4"/>
          <body name="panda_link3" pos="0 -0.316 0" quat="1 1 0 0">
            <joint name="panda_joint3" axis="0 0 1" range="-2.8973 2.8973"/>
            <geom name="link3" fromto="0 0 -0.12 0.0825 0 0" size="0.05" mass="3"/>
            <body name="panda_link4" pos="0.0825 0 0" quat="1 1 0 0">
              <joint name="panda_joint4" axis="0 0 1" range="-3.0718 -0.0698"/>
              <geom name="link4" fromto="0 0 0 -0.0825 0.384 0" size="0.05" mass="3"/>
              <body name="panda_link5" pos="-0.0825 0.384 0" quat="1 -1 0 0">
                <joint name="panda_joint5" axis="0 0 1" range="-2.8973 2.8973" class="arm_wrist"/>
                <geom name="link5" fromto="0 0 -0.22 0 0 0" size="0.045" mass="2"/>
                <body name="panda_link6" quat="1 1 0 0">
                  <joint name="panda_joint6" axis="0 0 1" range="-0.0175 3.7525" class="arm_wrist"/>
                  <geom name="link6" fromto="0 0 0 0.088 0 0" size="0.04" mass="1.5"/>
                  <body name="panda_link7" pos="0.088 0 0" quat="1 1 0 0">
                    <joint name="panda_joint7" axis="0 0 1" range="-2.8973 2.8973" class="arm_wrist"/>
                    <geom name="link7" fromto="0 0 -0.03 0 0 0.107" size="0.04" mass="0.6"/>
                    <body name="tool" pos="0 0 0.107">
                      <geom name="finger" fromto="0 0 0 0 0 0.13" size="0.012" mass="0.2" rgba="0.3 0.3 0.3 1"/>
                      <geom name="fingertip" type="sphere" pos="0 0 0.14" size="0.018" mass="0.05"
                            rgba="0.9 0.4 0.1 1" condim="1"/>
                      <site name="fingertip" pos="0 0 0.14" size="0.005"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="panda_act1" joint="panda_joint1" class="arm" ctrlrange="-2.8973 2.8973"/>
    <position name="panda_act2" joint="panda_joint2" class="arm" ctrlrange="-1.7628 1.7628"/>
    <position name="panda_act3" joint="panda_joint3" class="arm" ctrlrange="-2.8973 2.8973"/>
    <position name="panda_act4" joint="panda_joint4" class="arm" ctrlrange="-3.0718 -0.0698"/>
    <position name="panda_act5" joint="panda_joint5" class="arm_wrist" ctrlrange="-2.8973 2.8973"/>
    <position name="panda_act6" joint="panda_joint6" class="arm_wrist" ctrlrange="-0.0175 3.7525"/>
    <position name="panda_act7" joint="panda_joint7" class="arm_wrist" ctrlrange="-2.8973 2.8973"/>
  </actuator>
</mujoco>
