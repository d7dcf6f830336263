# Franka Kitchen's microwave: grasp the door's handle bar and pull the door open (README, "Franka Kitchen").
name: kitchen_microwave
description: Grasp the microwave's handle with the Franka's gripper and swing its door open to the benchmark's 0.75 rad.
scene:
  franka_kitchen:               # gymnasium-robotics' kitchen_env_model.xml, read from the installed package
    joints: [microwave]         # the element joints left free (every other element is fixed)
    contact: [microdoorroot]    # the bodies whose collision geoms the finger pads touch
    timestep: 0.008             # s, the physics step (the benchmark's is 0.002)
    iterations: 4               # constraint solver iterations per physics step (MJX: chained passes)
robot: franka_kitchen
base_body: panda0_mount            # Δs moves the robot's mount: the pose error of its docking at the kitchen
substeps: 5                     # control step 40 ms
benchmark: microwave            # judged by the benchmark's rule too (OBS_ELEMENT_GOALS, BONUS_THRESH)
object_joint: microwave
unit: deg
initial: 0.0
goal: -42.9718                  # -0.75 rad, the benchmark's goal
success_threshold: 17.1887      # 0.3 rad, the benchmark's BONUS_THRESH
bounds:                         # tasks --reach-bounds: ±1 x (5 cm, 5 cm, 10° yaw), the most the check reaches
  low: [-0.05, -0.05, 0, 0, 0, -10 deg]
  high: [0.05, 0.05, 0, 0, 0, 10 deg]
vary: [dx, dy, dyaw]            # a wheeled base's docking error on a flat floor: planar
hard_target: [0.04, -0.04, 0, 0, 0, 8 deg]   # 0.8 of the bounds
steps: 150                      # 6 s: the move from the benchmark's start posture, then the grasp, timed within the Franka's joint limits
budget: 60                      # iterations N a run may spend: a kitchen gradient costs 1-4 s here, not 0.1
grasp:
  body: microdoorroot
  position: [0.475, -0.108, 0.10]     # on the handle bar, 10 cm above its middle (at 8 cm the arm misses it by 3.5 mm with the robot docked 5 cm off in x and y)
  approach: [0.0, 0.5, -0.8660254]    # toward the door, tilted 60 degrees down (reach)
  fingers: [1.0, 0.0, 0.0]            # the fingers close along the door, around the vertical bar
  follow: 0.0                         # the hand keeps its turn: the bar turns inside the closed fingers (the benchmark door then reaches 0.02 rad of its goal; at 0.3, 0.31)
  sweep: -0.85                        # rad: the door's angle at the end of the pull
  ready: [0.922, 0.601, 0.101, -1.653, -0.729, 0.978, 1.247]   # the arm's ready posture's IK seed (difftransfer tasks --ready-posture, margin 0.3 rad)
  ready_step: 50                      # the straight joint-space move from the start posture to it, 2 s (the benchmark's servos lag a faster one by up to 1.3 rad)
  reach: 80
  close: 87
  sweep_step: 115
  standoff: 0.15
  open: 0.03                          # m a finger: 6 cm around the bar, closed at the hand's 5 cm/s by the sweep
camera: {lookat: [-0.6, 0.45, 1.9], distance: 1.6, azimuth: 60.0, elevation: -20.0}
