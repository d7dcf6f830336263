# Franka Kitchen's bottom burner knob: grasp its grip and turn it (README, "Franka Kitchen").
name: kitchen_knob
description: Grasp the bottom burner's knob with the Franka's gripper and turn it to the benchmark's -0.88 rad.
scene:
  franka_kitchen:
    joints: [knob_Joint_2]
    contact: [knob 2]
    timestep: 0.004             # half the other tasks' 8 ms: at 8 ms the benchmark's 2 ms step parted its judges (docs/franka-kitchen.md)
    iterations: 4
    near: 0.07                  # the fingers also touch every body within 7 cm of them (kitchen.neighbours)
robot: franka_kitchen
base_body: panda0_mount            # Δs moves the robot's mount: the pose error of its docking at the kitchen
substeps: 10                    # 40 ms control steps, as the other kitchen tasks
benchmark: bottom burner
object_joint: knob_Joint_2
unit: deg
initial: 0.0
goal: -50.4203                  # -0.88 rad, the benchmark's goal
success_threshold: 17.1887      # 0.3 rad, the benchmark's BONUS_THRESH
bounds:                         # tasks --reach-bounds: ±1.6 x (5 cm, 5 cm, 10° yaw), the most the check reaches
  low: [-0.08, -0.08, 0, 0, 0, -16 deg]
  high: [0.08, 0.08, 0, 0, 0, 16 deg]
vary: [dx, dy, dyaw]            # a wheeled base's docking error on a flat floor: planar
hard_target: [0.064, -0.064, 0, 0, 0, 12.8 deg]   # 0.8 of the bounds
steps: 150                      # 6 s: the move from the benchmark's start posture, then the grasp, timed within the Franka's joint limits
budget: 60                      # iterations N a run may spend: a kitchen gradient costs 1-4 s here, not 0.1
grasp:
  body: knob 2
  position: [0.0, 0.0, 0.05]          # on the knob's axis, 1.2 cm out from its grip's middle
  approach: [0.0, 0.0, -1.0]          # along the knob's axis, toward the stove
  fingers: [1.0, 0.0, 0.0]            # across the grip's narrow side
  sweep: -1.0                         # rad
  ready: [-0.867, -1.161, 1.285, -2.291, -2.788, 1.481, -2.416]   # the arm's ready posture's IK seed (difftransfer tasks --ready-posture, margin 0.1 rad: none keeps 0.3 clear)
  ready_step: 50                      # the straight joint-space move from the start posture to it, 2 s (the benchmark's servos lag a faster one by up to 1.3 rad)
  reach: 80
  close: 87
  sweep_step: 115
  standoff: 0.15
camera: {lookat: [-0.25, 0.55, 2.2], distance: 1.5, azimuth: 60.0, elevation: -20.0}
