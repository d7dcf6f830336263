# Open Drawer Handle Pose: Open Drawer Handle's shapes on a chest that is also moved by Δs, the
# shape and the pose transferred together (issue #40: one protocol task with both). The shape
# parameters and their bounds are Open Drawer Handle's (its task file says how they were chosen);
# Δs and its bounds are Open Drawer's, whose random targets vary x, y and yaw. The source is the
# same demonstration, on the source handle at Δs = 0.
name: open_drawer_handle_pose
description: Hook the middle drawer's handle bar, of another standoff, length and height, on a chest moved by Δs, and pull the drawer out 15 cm.
scene: open_drawer.xml
object_joint: drawer_middle_slide
unit: m
initial: 0.0
goal: 0.15
success_threshold: 0.02
bounds:                   # Δs as Open Drawer's
  low: [-0.15, -0.15, -0.05, -5 deg, -5 deg, -45 deg]
  high: [0.15, 0.15, 0.05, 5 deg, 5 deg, 45 deg]
hard_target: [-0.03, 0.03, 0.0, 0.0, 0.0, 30 deg]   # Open Drawer's hard target, with the handle's
vary: [dx, dy, dyaw]      # random targets vary the pose as Open Drawer's and the shape
# How the shape bounds were chosen (#40): the source's fingertip hooks the bar only while the
# bar stays within its reach, 2.8 cm above or below the fingertip's path (its 1.8 cm radius and
# the bar's 1 cm) and less than 15.3 cm farther out than the source's (the pull ends 41.5 cm in
# front of the chest). Direct, which needs that contact for a gradient, fails beyond it; the path
# search reaches the bar through shapes in between. Measured on the hard target and the 8
# random targets of seed 0 (`difftransfer transfer --task open_drawer_handle [--method direct]`
# and `difftransfer transfer-many --task open_drawer_handle --random 8 --seed 0 [--method
# direct]`), on a shared 2-core CPU: the default 9/9 (16 min for the 9 together); Direct 1/9
# (7 end at once with a zero gradient, the fingertip never touching the bar; one succeeds; one,
# in contact, had not ended after 17 min, which the default solved in N = 3). Over the first
# slice's bounds (standoff to 0.10, no height) Direct solved 9/9; with the height to +-4.5 cm,
# 5/9. Height +-5 cm is the drawer front's own; a standoff of 25 cm brings the pulled bar to 2 cm
# in front of the robot's base, which the default still reached (N = 28 and 45 at 0.24, 0.23).
shape:
  standoff:
    unit: m
    bounds: [-0.03, 0.25]   # -0.03: the gap behind the bar still takes the fingertip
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
  height:
    unit: m
    bounds: [-0.05, 0.05]   # the drawer front's half-height: the bar stays on the front
    hard_target: 0.04
    description: the handle bar higher on the drawer front (its posts with it)
    effects:
      - {geom: drawer_middle_handle, pos: [0, 0, 1]}
      - {geom: handle_post_left, pos: [0, 0, 1]}
      - {geom: handle_post_right, pos: [0, 0, 1]}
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
