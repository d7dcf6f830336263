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
home: [1.209, -0.677, -0.504, -1.833, -1.000, 0.486, 0.750, 0.040, 0.040]   # demos.ready_posture (margin 0.3 rad)
base_body: slidecabinet
substeps: 5
benchmark: slide cabinet
object_joint: slide_cabinet
unit: m
initial: 0.0
goal: 0.37                      # the benchmark's goal
success_threshold: 0.3          # the benchmark's BONUS_THRESH
bounds:                         # kitchen.reach_bounds: 0.4 x (5 cm, 5 cm, 3 cm, 5°, 5°, 10°)
  low: [-0.02, -0.02, -0.012, -2 deg, -2 deg, -4 deg]
  high: [0.02, 0.02, 0.012, 2 deg, 2 deg, 4 deg]
vary: [dx, dy, dz, droll, dpitch, dyaw]
hard_target: [0.016, -0.016, 0, 0, 0, 3.2 deg]
steps: 80                       # 3.2 s: room for the script timed within the Franka's joint limits (fingers at 5 cm/s)
budget: 60                      # iterations N a run may spend: a kitchen gradient costs 1-4 s here, not 0.1
grasp:
  body: slidelink
  position: [-0.183, -0.123, -0.1]    # on the handle bar, 10 cm below its middle
  approach: [0.0, 0.8660254, -0.5]    # toward the door, tilted 30 degrees down
  fingers: [1.0, 0.0, 0.0]            # along the slide: the fingers push the bar
  sweep: 0.42                         # m
  reach: 15
  close: 22
  sweep_step: 50
  standoff: 0.15
camera: {lookat: [0.0, 0.55, 2.4], distance: 1.6, azimuth: 60.0, elevation: -20.0}
