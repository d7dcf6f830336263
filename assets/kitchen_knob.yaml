# Franka Kitchen's bottom burner knob: grasp its grip and turn it (README, "Franka Kitchen").
name: kitchen_knob
description: Grasp the bottom burner's knob with the Franka's gripper and turn it to the benchmark's -0.88 rad.
scene:
  franka_kitchen:
    joints: [knob_Joint_2]
    contact: [knob 2]
    timestep: 0.008
    iterations: 4
    near: 0.07                  # the fingers also touch every body within 7 cm of them (kitchen.neighbours)
robot: franka_kitchen
home: [2.269, 1.179, -1.847, -2.287, -2.833, 1.487, -2.353, 0.040, 0.040]   # the grasp's IK 0.15 m back (demos.ready_posture finds no posture 0.1 rad clear of the joint limits)
base_body: ovenroot             # Δs moves the stove, its knobs with it
substeps: 5
benchmark: bottom burner
object_joint: knob_Joint_2
unit: deg
initial: 0.0
goal: -50.4203                  # -0.88 rad, the benchmark's goal
success_threshold: 17.1887      # 0.3 rad, the benchmark's BONUS_THRESH
bounds:                         # kitchen.reach_bounds: 0.3 x (5 cm, 5 cm, 3 cm, 5°, 5°, 10°)
  low: [-0.015, -0.015, -0.009, -1.5 deg, -1.5 deg, -3 deg]
  high: [0.015, 0.015, 0.009, 1.5 deg, 1.5 deg, 3 deg]
vary: [dx, dy, dz, droll, dpitch, dyaw]
hard_target: [0.012, -0.012, 0, 0, 0, 2.4 deg]
steps: 80                       # 3.2 s: room for the script timed within the Franka's joint limits (fingers at 5 cm/s)
budget: 60                      # iterations N a run may spend: a kitchen gradient costs 1-4 s here, not 0.1
grasp:
  body: knob 2
  position: [0.0, 0.0, 0.05]          # on the knob's axis, 1.2 cm out from its grip's middle
  approach: [0.0, 0.0, -1.0]          # along the knob's axis, toward the stove
  fingers: [1.0, 0.0, 0.0]            # across the grip's narrow side
  sweep: -1.0                         # rad
  reach: 15
  close: 22
  sweep_step: 50
  standoff: 0.15
camera: {lookat: [-0.25, 0.55, 2.2], distance: 1.5, azimuth: 60.0, elevation: -20.0}
