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
robot: franka_kitchen
home: [-1.688, 0.314, 2.563, -2.376, -2.083, 0.488, 2.181, 0.000, 0.000]   # demos.ready_posture (margin 0.3 rad)
base_body: lightswitchbaseroot
substeps: 5
benchmark: light switch
object_joint: light_switch
unit: deg
initial: 0.0
goal: -39.5341                  # -0.69 rad, the benchmark's goal
success_threshold: 17.1887      # 0.3 rad, the benchmark's BONUS_THRESH
bounds:                         # kitchen.reach_bounds: 0.6 x (5 cm, 5 cm, 3 cm, 5°, 5°, 10°)
  low: [-0.03, -0.03, -0.018, -3 deg, -3 deg, -6 deg]
  high: [0.03, 0.03, 0.018, 3 deg, 3 deg, 6 deg]
vary: [dx, dy, dz, droll, dpitch, dyaw]
hard_target: [0.024, -0.024, 0, 0, 0, 4.8 deg]
steps: 80                       # 3.2 s: room for the script timed within the Franka's joint limits (fingers at 5 cm/s)
budget: 60                      # iterations N a run may spend: a kitchen gradient costs 1-4 s here, not 0.1
grasp:
  body: lightswitchroot
  position: [0.0613, -0.075, 0.0]     # beside the lever's tip, on the side it is pushed from
  approach: [0.0, 1.0, 0.0]
  fingers: [1.0, 0.0, 0.0]
  sweep: -0.75                        # rad
  open: 0.0                           # the fingers stay shut: a push
  closed: 0.0
  reach: 15
  close: 22
  sweep_step: 50
  standoff: 0.15
camera: {lookat: [-0.35, 0.5, 2.3], distance: 1.6, azimuth: 60.0, elevation: -20.0}
