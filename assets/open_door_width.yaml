# Open Door Width: Open Door's skill transferred to a door of another width (issue #40, shape
# transfer). The door's free edge and its handle stay where they are; its hinge moves out with
# the frame's left post, so the handle is farther from the hinge. The scene is open_door.xml.
name: open_door_width
description: Push a door of another width (its hinge farther from the handle) open to 30 degrees.
scene: open_door.xml
object_joint: door_hinge
unit: deg
initial: 0.0
goal: 30.0
success_threshold: 5.0
bounds:                   # Δs as Open Door's
  low: [-0.15, -0.15, -0.05, -5 deg, -5 deg, -45 deg]
  high: [0.15, 0.15, 0.05, 5 deg, 5 deg, 45 deg]
hard_target: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
vary: []                  # random targets vary the shape alone
shape:
  width:
    unit: m
    bounds: [-0.2, 0.3]     # the source actions (Direct) open it within 5 degrees for about -0.06..0.11 only
    hard_target: 0.25
    description: the door wider; the hinge and the frame's left post move out, the free edge and the handle stay
    effects:
      - {body: door, pos: [0, 1, 0]}
      - {geom: door_panel, pos: [0, -0.5, 0], size: [0, 0.5, 0]}
      - {geom: door_handle, pos: [0, -1, 0]}
      - {geom: frame_left, pos: [0, 1, 0]}
      - {geom: frame_top, pos: [0, 0.5, 0], size: [0, 0.5, 0]}
steps: 200
learning_rate: 0.02
waypoints:                # Open Door's demonstration, on the source door
  - arc: {hinge: [0.0, 0.25, 0.0], axis: z, radius: [-0.10, -0.40, 0.0], angles_deg: [0.0], steps: [35]}
  - arc: {hinge: [0.0, 0.25, 0.0], axis: z, radius: [-0.03, -0.40, 0.0],
          angles_deg: [-2.0, 8.0, 18.0, 26.0, 30.0], steps: [50, 65, 80, 95, 108]}
  - arc: {hinge: [0.0, 0.25, 0.0], axis: z, radius: [-0.10, -0.40, 0.0], angles_deg: [30.0], steps: [125]}
camera: {lookat: [0.4, 0.0, 0.25], distance: 1.6, azimuth: 60.0, elevation: -25.0}
