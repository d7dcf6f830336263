# Close Grill: a task of ros_difftransfer (see README, "Your own task", for every field).
name: close_grill
description: Close the open lid of a grill (hinge at its back edge) by pushing it down.
scene: close_grill.xml
object_joint: lid_hinge
unit: deg                 # the joint is a hinge: initial, goal and threshold in degrees
initial: 60.0
goal: 0.0
success_threshold: 5.0
# Task space of Δs = (dx, dy, dz [m], droll, dpitch, dyaw [rad, or "N deg"])
bounds:
  low: [-0.15, -0.15, -0.05, -5 deg, -5 deg, -90 deg]
  high: [0.15, 0.15, 0.05, 5 deg, 5 deg, 90 deg]
hard_target: [0.12, -0.12, 0.0, 0.0, 0.0, -30 deg]   # the source actions never touch the lid there
steps: 200                # 2 s at 10 ms: room for the script timed within the Panda's joint limits
learning_rate: 0.02
# Fingertip waypoints in the object base's frame, at control steps; the demonstration is
# inverse kinematics through them (`difftransfer demos`)
waypoints:
  - {step: 20, position: [-0.05, 0.0, 0.40]}
  - {step: 38, position: [0.12, 0.0, 0.40]}
  - arc: {hinge: [0.13, 0.0, 0.07], axis: y, radius: [-0.2, 0.0, 0.09], angles_deg: [70.0], steps: [50]}
  - arc: {hinge: [0.13, 0.0, 0.07], axis: y, radius: [-0.2, 0.0, 0.033],
          angles_deg: [64.0, 55.0, 45.0, 35.0, 25.0, 15.0, 5.0, -3.0], steps: [60, 68, 76, 84, 92, 100, 110, 122]}
camera: {lookat: [0.4, 0.0, 0.25], distance: 1.5, azimuth: 60.0, elevation: -35.0}   # renders (difftransfer render)
