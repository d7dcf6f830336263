# Franka Kitchen's light switch: push its lever over with the closed gripper (README, "Franka Kitchen").
name: kitchen_light_switch
description: Push the light switch's lever over with the Franka's closed gripper, to the benchmark's -0.69 rad.
scene:
  franka_kitchen:
    joints: [light_switch]
    contact: [lightswitchroot]
    timestep: 0.008
    iterations: 4
    near: 0.07                  # the fingers also touch every body within 7 cm of them (kitchen.neighbours)
    guard: true                 # and the hand and every pad touch those too (kitchen.build_spec): transfers struck knobs 2 and 4
robot: franka_kitchen
base_body: panda0_mount            # Δs moves the robot's mount: the pose error of its docking at the kitchen
substeps: 5
benchmark: light switch
object_joint: light_switch
unit: deg
initial: 0.0
goal: -39.5341                  # -0.69 rad, the benchmark's goal
success_threshold: 17.1887      # 0.3 rad, the benchmark's BONUS_THRESH
bounds:                         # tasks --reach-bounds: ±2 x (5 cm, 5 cm, 10° yaw), the most the check reaches (it tries up to 2)
  low: [-0.1, -0.1, 0, 0, 0, -20 deg]
  high: [0.1, 0.1, 0, 0, 0, 20 deg]
vary: [dx, dy, dyaw]            # a wheeled base's docking error on a flat floor: planar
hard_target: [0.08, -0.08, 0, 0, 0, 16 deg]   # 0.8 of the bounds
steps: 150                      # 6 s: the move from the benchmark's start posture, then the grasp, timed within the Franka's joint limits
budget: 60                      # iterations N a run may spend: a kitchen gradient costs 1-4 s here, not 0.1
grasp:
  body: lightswitchroot
  position: [0.0613, -0.075, 0.0]     # beside the lever's tip, on the side it is pushed from
  approach: [0.0, 1.0, 0.0]
  fingers: [1.0, 0.0, 0.0]
  sweep: -0.75                        # rad
  open: 0.0                           # the fingers stay shut: a push
  closed: 0.0
  ready: [0.572, -0.261, 0.220, -2.354, -1.999, 0.685, 2.277]   # the arm's ready posture's IK seed (difftransfer tasks --ready-posture, margin 0.3 rad)
  ready_step: 50                      # the straight joint-space move from the start posture to it, 2 s (the benchmark's servos lag a faster one by up to 1.3 rad)
  reach: 80
  close: 87
  sweep_step: 115
  standoff: 0.15
camera: {lookat: [-0.35, 0.5, 2.3], distance: 1.6, azimuth: 60.0, elevation: -20.0}
