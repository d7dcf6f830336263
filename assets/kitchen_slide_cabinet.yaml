# Franka Kitchen's slide cabinet: grasp the door's handle and slide it open (README, "Franka Kitchen").
name: kitchen_slide_cabinet
description: Grasp the slide cabinet's handle with the Franka's gripper and slide its door open to the benchmark's 0.37 m.
scene:
  franka_kitchen:
    joints: [slide_cabinet]
    contact: [slidelink]
    timestep: 0.008
    iterations: 4
robot: franka_kitchen
base_body: panda0_mount            # Δs moves the robot's mount: the pose error of its docking at the kitchen
substeps: 5
benchmark: slide cabinet
object_joint: slide_cabinet
unit: m
initial: 0.0
goal: 0.37                      # the benchmark's goal
success_threshold: 0.3          # the benchmark's BONUS_THRESH
bounds:                         # tasks --reach-bounds: ±2 x (5 cm, 5 cm, 10° yaw), the most the check reaches (it tries up to 2)
  low: [-0.1, -0.1, 0, 0, 0, -20 deg]
  high: [0.1, 0.1, 0, 0, 0, 20 deg]
vary: [dx, dy, dyaw]            # a wheeled base's docking error on a flat floor: planar
hard_target: [0.08, -0.08, 0, 0, 0, 16 deg]   # 0.8 of the bounds
steps: 150                      # 6 s: the move from the benchmark's start posture, then the grasp, timed within the Franka's joint limits
budget: 60                      # iterations N a run may spend: a kitchen gradient costs 1-4 s here, not 0.1
grasp:
  body: slidelink
  position: [-0.183, -0.123, -0.1]    # on the handle bar, 10 cm below its middle
  approach: [0.0, 0.8660254, -0.5]    # toward the door, tilted 30 degrees down
  fingers: [1.0, 0.0, 0.0]            # along the slide: the fingers push the bar
  sweep: 0.42                         # m
  ready: [-0.459, -0.642, 0.46, -1.897, 0.291, 0.793, -0.014]   # the arm's ready posture's IK seed (difftransfer tasks --ready-posture, margin 0.3 rad)
  ready_step: 50                      # the straight joint-space move from the start posture to it, 2 s (the benchmark's servos lag a faster one by up to 1.3 rad)
  reach: 80
  close: 87
  sweep_step: 115
  standoff: 0.15
camera: {lookat: [0.0, 0.55, 2.4], distance: 1.6, azimuth: 60.0, elevation: -20.0}
