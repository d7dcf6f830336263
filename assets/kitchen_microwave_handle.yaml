# Franka Kitchen's microwave at another shape: its handle bar moved along the door, toward the
# hinge (issue #40, a shape task on a kitchen element). Kitchen Microwave's skill, its source
# demonstration on the benchmark's own handle (σ = 0): the same script, the same actions.
#
# How the shape was chosen, measured in the C engine (the scene's replay and the benchmark's
# judge on its own model with the same edit), the source actions at Δs = 0:
# - Up or down the door (along the bar) changes nothing the grasp needs: at -5..+5 cm the
#   source still swings the door to 45-47 deg (benchmark 0.78-0.81 rad, goal 0.75): no transfer
#   to make. Across the door (its x, toward the hinge) the fingers, 3 cm a side of the bar,
#   lose it: at -2 cm the door reaches 12.5 deg in the scene (fails) and 0.64 rad by the
#   benchmark (passes: the judges part), at -3 cm about 5 deg / 0.26 rad, at -4 cm 2.6 deg /
#   0.14 rad, at -5 cm 1.8 deg / 0.08 rad, at -6 cm 0 / 0 (both fail).
# - Low bound -6 cm: a demonstration scripted on the moved handle (the grasp moved with it,
#   shape.grasp_at) still passes both judges there (the door to about 40 deg in the scene, 0.63 rad by the
#   benchmark; at -5 cm 0.65 rad); at -7 cm the script no longer fits the task's 150 steps within the Franka's limits, and
#   the IK misses the sweep by 1.6 cm at -8 cm, the grasp itself by 1.1 cm at -12 cm.
# - High bound +2 cm: the bar (2 cm radius) then ends 2 mm inside the door's free edge (0.518 m
#   from the hinge); the source still passes there (48.3 deg, 0.82 rad).
# - Hard target -5 cm: the source fails by both judges there (1.8 deg, 0.08 rad; at σ = 0 it
#   passes both, 46.7 deg and 0.81 rad).
name: kitchen_microwave_handle
description: Grasp the microwave's handle, moved along the door toward its hinge, and swing the door open to the benchmark's 0.75 rad.
scene:
  franka_kitchen:               # gymnasium-robotics' kitchen_env_model.xml, read from the installed package
    joints: [microwave]         # the element joints left free (every other element is fixed)
    contact: [microdoorroot]    # the bodies whose collision geoms the finger pads touch
    timestep: 0.008             # s, the physics step (the benchmark's is 0.002)
    iterations: 4               # constraint solver iterations per physics step (MJX: chained passes)
robot: franka_kitchen
base_body: panda0_mount            # Δs moves the robot's mount: the pose error of its docking at the kitchen
substeps: 5                     # control step 40 ms
benchmark: microwave            # judged by the benchmark's rule too (OBS_ELEMENT_GOALS, BONUS_THRESH)
object_joint: microwave
unit: deg
initial: 0.0
goal: -42.9718                  # -0.75 rad, the benchmark's goal
success_threshold: 17.1887      # 0.3 rad, the benchmark's BONUS_THRESH
bounds:                         # tasks --reach-bounds: ±1 x (5 cm, 5 cm, 10° yaw), the most the check reaches
  low: [-0.05, -0.05, 0, 0, 0, -10 deg]
  high: [0.05, 0.05, 0, 0, 0, 10 deg]
vary: []                        # random targets vary the shape alone (Δs bounds: Kitchen Microwave's)
hard_target: [0, 0, 0, 0, 0, 0]   # the shape alone (shape.offset.hard_target)
shape:
  offset:
    unit: m
    bounds: [-0.06, 0.02]     # measured, above: -0.06 a demonstration on the moved handle still passes; +0.02 the door's edge
    hard_target: -0.05
    description: the handle bar (with its two posts) moved along the door, toward the hinge when negative
    effects:                  # the door's collision geoms as the scene names them (their visual twins move with them)
      - {geom: microdoorroot_col223, pos: [1, 0, 0]}   # the bar
      - {geom: microdoorroot_col224, pos: [1, 0, 0]}   # its upper post
      - {geom: microdoorroot_col225, pos: [1, 0, 0]}   # its lower post
steps: 150                      # 6 s: the move from the benchmark's start posture, then the grasp, timed within the Franka's joint limits
budget: 60                      # iterations N a run may spend: a kitchen gradient costs 1-4 s here, not 0.1
grasp:
  body: microdoorroot
  position: [0.475, -0.108, 0.10]     # on the handle bar, 10 cm above its middle (at 8 cm the arm misses it by 3.5 mm with the robot docked 5 cm off in x and y)
  approach: [0.0, 0.5, -0.8660254]    # toward the door, tilted 60 degrees down (reach)
  fingers: [1.0, 0.0, 0.0]            # the fingers close along the door, around the vertical bar
  follow: 0.0                         # the hand keeps its turn: the bar turns inside the closed fingers (the benchmark door then reaches 0.02 rad of its goal; at 0.3, 0.31)
  sweep: -0.85                        # rad: the door's angle at the end of the pull
  ready: [0.922, 0.601, 0.101, -1.653, -0.729, 0.978, 1.247]   # the arm's ready posture's IK seed (difftransfer tasks --ready-posture, margin 0.3 rad)
  ready_step: 50                      # the straight joint-space move from the start posture to it, 2 s (the benchmark's servos lag a faster one by up to 1.3 rad)
  reach: 80
  close: 87
  sweep_step: 115
  standoff: 0.15
  open: 0.03                          # m a finger: 6 cm around the bar, closed at the hand's 5 cm/s by the sweep
camera: {lookat: [-0.6, 0.45, 1.9], distance: 1.6, azimuth: 60.0, elevation: -20.0}
