# Open Door: a task of ros_difftransfer (see README, "Your own task", for every field).
name: open_door
description: Push a door (hinged on its left edge, with a handle) open to 30 degrees.
scene: open_door.xml
object_joint: door_hinge
unit: deg
initial: 0.0
goal: 30.0
success_threshold: 5.0
bounds:
  low: [-0.15, -0.15, -0.05, -5 deg, -5 deg, -45 deg]
  high: [0.15, 0.15, 0.05, 5 deg, 5 deg, 45 deg]
hard_target: [0.0, 0.12, 0.0, 0.0, 0.0, 15 deg]
steps: 200                # 2 s at 10 ms: room for the script timed within the Panda's joint limits
learning_rate: 0.02
waypoints:
  - arc: {hinge: [0.0, 0.25, 0.0], axis: z, radius: [-0.10, -0.40, 0.0], angles_deg: [0.0], steps: [35]}
  - arc: {hinge: [0.0, 0.25, 0.0], axis: z, radius: [-0.03, -0.40, 0.0],
          angles_deg: [-2.0, 8.0, 18.0, 26.0, 30.0], steps: [50, 65, 80, 95, 108]}
  - arc: {hinge: [0.0, 0.25, 0.0], axis: z, radius: [-0.10, -0.40, 0.0], angles_deg: [30.0], steps: [125]}
camera: {lookat: [0.4, 0.0, 0.25], distance: 1.6, azimuth: 60.0, elevation: -25.0}   # renders (difftransfer render)
