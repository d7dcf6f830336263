# An action sequence for one task at one object base pose change, with all that a replay needs.
std_msgs/Header header
string task
string scene_file           # MJCF path relative to the package's assets/
string scene_sha256         # hash of the scene file the actions were made for
float64[] delta             # object base pose change: dx dy dz [m], droll dpitch dyaw [rad]
float64 control_dt          # seconds per control step
string[] joint_names        # the m actuated joints, in column order
uint32 steps                # T
float64[] actuator_targets  # T*m joint position targets [rad], row-major (step, joint)
float64[] initial_qpos      # initial robot joint positions [rad] (m)
float64[] initial_qvel      # initial robot joint velocities [rad/s] (m)
