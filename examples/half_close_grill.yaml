# A fifth task, as a user adds one (README, "Your own task"): the Close Grill scene, but the lid
# is to be closed only halfway, to 30 degrees. Paths are relative to this file.
name: half_close_grill
description: Push the open lid of a grill halfway down, from 60 to 30 degrees.
scene: ../assets/close_grill.xml
object_joint: lid_hinge
unit: deg
initial: 60.0
goal: 30.0
success_threshold: 5.0
bounds:
  low: [-0.15, -0.15, -0.05, -5 deg, -5 deg, -90 deg]
  high: [0.15, 0.15, 0.05, 5 deg, 5 deg, 90 deg]
hard_target: [0.1, -0.1, 0.0, 0.0, 0.0, -20 deg]
steps: 220                # 2.2 s at 10 ms: room for the script timed within the Panda's joint limits (2.04 s)
learning_rate: 0.02
waypoints:
  - {step: 20, position: [-0.05, 0.0, 0.40]}
  - {step: 38, position: [0.12, 0.0, 0.40]}
  - arc: {hinge: [0.13, 0.0, 0.07], axis: y, radius: [-0.2, 0.0, 0.09], angles_deg: [70.0], steps: [50]}
  - arc: {hinge: [0.13, 0.0, 0.07], axis: y, radius: [-0.2, 0.0, 0.033],
          angles_deg: [64.0, 55.0, 45.0, 38.0, 33.0], steps: [60, 70, 80, 90, 105]}   # slow at the end: the lid coasts
  - {step: 113, position: [-0.020, 0.0, 0.207]}  # hold the tip where the arc ended ...
  - {step: 135, position: [-0.020, 0.0, 0.337]}  # ... then lift it straight up, off the lid
camera: {lookat: [0.4, 0.0, 0.25], distance: 1.5, azimuth: 60.0, elevation: -35.0}
