# Open Drawer: a task of ros_difftransfer (see README, "Your own task", for every field).
name: open_drawer
description: Hook the handle of the middle of three drawers and pull it out 15 cm.
scene: open_drawer.xml
object_joint: drawer_middle_slide
unit: m                   # the joint is a slide: initial, goal and threshold in metres
initial: 0.0
goal: 0.15
success_threshold: 0.02
bounds:
  low: [-0.15, -0.15, -0.05, -5 deg, -5 deg, -45 deg]
  high: [0.15, 0.15, 0.05, 5 deg, 5 deg, 45 deg]
hard_target: [-0.03, 0.03, 0.0, 0.0, 0.0, 30 deg]
steps: 200                # 2 s at 10 ms: room for the script timed within the Panda's joint limits
learning_rate: 0.005      # at 0.02 the first step pulls the fingertip out from behind the handle
waypoints:
  - {step: 30, position: [-0.232, 0.0, 0.10]}
  - {step: 45, position: [-0.232, 0.0, 0.0]}
  - {step: 60, position: [-0.30, 0.0, 0.0]}
  - {step: 75, position: [-0.35, 0.0, 0.0]}
  - {step: 90, position: [-0.39, 0.0, 0.0]}
  - {step: 105, position: [-0.415, 0.0, 0.0]}
  - {step: 112, position: [-0.415, 0.0, 0.0]}
  - {step: 125, position: [-0.40, 0.0, 0.10]}
camera: {lookat: [0.4, 0.0, 0.25], distance: 1.6, azimuth: 60.0, elevation: -25.0}   # renders (difftransfer render)
