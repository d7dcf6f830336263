# Change Clock: a task of ros_difftransfer (see README, "Your own task", for every field).
name: change_clock
description: Turn a clock's hand from 12 to 2 o'clock by pushing its side.
scene: change_clock.xml
object_joint: hand_hinge
unit: deg
initial: 0.0
goal: 60.0
success_threshold: 5.0
bounds:
  low: [-0.15, -0.15, -0.05, -5 deg, -5 deg, 0 deg]
  high: [0.15, 0.15, 0.05, 5 deg, 5 deg, 72 deg]
hard_target: [0.06, -0.06, 0.0, 0.0, 0.0, 12 deg]
steps: 200                # 2 s at 10 ms: room for the script timed within the Panda's joint limits
learning_rate: 0.02
waypoints:
  - arc: {hinge: [-0.18, 0.0, 0.0], axis: x, radius: [0.0, 0.0, 0.09], angles_deg: [-20.0], steps: [30]}
  - arc: {hinge: [-0.07, 0.0, 0.0], axis: x, radius: [0.0, 0.0, 0.09],
          angles_deg: [-20.0, -10.0, 5.0, 20.0, 35.0, 41.0, 30.0], steps: [45, 55, 67, 79, 91, 101, 110]}
  - arc: {hinge: [-0.18, 0.0, 0.0], axis: x, radius: [0.0, 0.0, 0.09], angles_deg: [30.0], steps: [124]}
camera: {lookat: [0.4, 0.0, 0.25], distance: 1.6, azimuth: 60.0, elevation: -25.0}   # renders (difftransfer render)
