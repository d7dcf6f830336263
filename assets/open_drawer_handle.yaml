# Open Drawer Handle: Open Drawer's skill transferred to a drawer whose handle bar has another
# standoff (how far it stands out from the drawer front) and length (issue #40, shape transfer).
# The scene is open_drawer.xml; `shape` says what each parameter moves or stretches.
name: open_drawer_handle
description: Hook the middle drawer's handle bar, of another standoff and length, and pull the drawer out 15 cm.
scene: open_drawer.xml
object_joint: drawer_middle_slide
unit: m
initial: 0.0
goal: 0.15
success_threshold: 0.02
bounds:                   # Δs as Open Drawer's
  low: [-0.15, -0.15, -0.05, -5 deg, -5 deg, -45 deg]
  high: [0.15, 0.15, 0.05, 5 deg, 5 deg, 45 deg]
hard_target: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
vary: []                  # random targets vary the shape alone
shape:
  standoff:
    unit: m
    bounds: [-0.03, 0.10]   # the source actions (Direct) pull it within 2 cm for about -0.008..0.028 only
    hard_target: 0.08
    description: the handle bar farther from the drawer front; its two posts stretch to reach it
    effects:
      - {geom: drawer_middle_handle, pos: [-1, 0, 0]}
      - {geom: handle_post_left, pos: [-0.5, 0, 0], size: [0.5, 0, 0]}
      - {geom: handle_post_right, pos: [-0.5, 0, 0], size: [0.5, 0, 0]}
  length:
    unit: m
    bounds: [-0.08, 0.1]
    description: the handle bar longer (its half-length grows by half of it); its posts move out with its ends
    effects:
      - {geom: drawer_middle_handle, size: [0, 0.5, 0]}
      - {geom: handle_post_left, pos: [0, 0.5, 0]}
      - {geom: handle_post_right, pos: [0, -0.5, 0]}
steps: 200
learning_rate: 0.005
waypoints:                # Open Drawer's demonstration, on the source handle
  - {step: 30, position: [-0.232, 0.0, 0.10]}
  - {step: 45, position: [-0.232, 0.0, 0.0]}
  - {step: 60, position: [-0.30, 0.0, 0.0]}
  - {step: 75, position: [-0.35, 0.0, 0.0]}
  - {step: 90, position: [-0.39, 0.0, 0.0]}
  - {step: 105, position: [-0.415, 0.0, 0.0]}
  - {step: 112, position: [-0.415, 0.0, 0.0]}
  - {step: 125, position: [-0.40, 0.0, 0.10]}
camera: {lookat: [0.4, 0.0, 0.25], distance: 1.6, azimuth: 60.0, elevation: -25.0}
