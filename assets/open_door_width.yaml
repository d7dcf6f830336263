# Open Door Width: Open Door's skill transferred to a door of another width and height (issue #40,
# shape transfer). The hinge stays where it is: a wider door's free edge, its handle and the
# frame's right post move out, a narrower one's in; a taller door reaches lower (its top stays
# under the lintel). The scene is open_door.xml.
name: open_door_width
description: Push a door of another width and height open to 30 degrees.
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
# How the shape bounds were chosen (#40): the fingertip keeps its contact with the panel over
# every width and height that still has panel where the source pushes (40 cm from the hinge, at
# the panel's middle height), and there Direct's gradient through that contact succeeds: with the
# first slice's width (the hinge moving out, the free edge staying) Direct solved 9/9, and still
# the 4 of 9 that ended over [-0.35, 0.45] (N = 5 to 9). The source's fingertip misses a door
# narrower by more than 10.5 cm (its free edge inside the push) or shorter by more than 32 cm
# (its bottom edge above it), and a gradient there is zero. So the width goes from a 15 cm door
# to an 80 cm one and the height from 10 cm to 70 cm. Measured on the hard target and the 8
# random targets of seed 0 (`difftransfer transfer --task open_door_width [--method direct]`,
# `difftransfer transfer-many --task open_door_width --random 8 --seed 0 [--method direct]`) on
# a shared 2-core CPU, 20 min a method for the 9 together: the default 9/9 (N = 1 to 15, the hard
# target 42 after one re-plan; the 15 cm door in 15), Direct 4/9 (the 5 where the fingertip
# misses the panel end at once with a zero gradient; the 4 it solves, the source actions already
# open within 5 degrees).
shape:
  width:
    unit: m
    bounds: [-0.35, 0.3]
    hard_target: -0.2
    description: the door wider or narrower; the hinge stays, the free edge, the handle and the frame's right post move
    effects:
      - {geom: door_panel, pos: [0, -0.5, 0], size: [0, 0.5, 0]}
      - {geom: door_handle, pos: [0, -1, 0]}
      - {geom: frame_right, pos: [0, -1, 0]}
      - {geom: frame_top, pos: [0, -0.5, 0], size: [0, 0.5, 0]}
  height:
    unit: m
    bounds: [-0.5, 0.1]
    hard_target: -0.4
    description: the door taller (its bottom edge lower; the top, under the frame's lintel, stays); the handle stays at the panel's middle
    effects:
      - {geom: door_panel, pos: [0, 0, -0.5], size: [0, 0, 0.5]}
      - {geom: door_handle, pos: [0, 0, -0.5]}
steps: 200
learning_rate: 0.02
waypoints:                # Open Door's demonstration, on the source door
  - arc: {hinge: [0.0, 0.25, 0.0], axis: z, radius: [-0.10, -0.40, 0.0], angles_deg: [0.0], steps: [35]}
  - arc: {hinge: [0.0, 0.25, 0.0], axis: z, radius: [-0.03, -0.40, 0.0],
          angles_deg: [-2.0, 8.0, 18.0, 26.0, 30.0], steps: [50, 65, 80, 95, 108]}
  - arc: {hinge: [0.0, 0.25, 0.0], axis: z, radius: [-0.10, -0.40, 0.0], angles_deg: [30.0], steps: [125]}
camera: {lookat: [0.4, 0.0, 0.25], distance: 1.6, azimuth: 60.0, elevation: -25.0}
