# Franka Kitchen's microwave: grasp the door's handle bar and pull the door open (README, "Franka Kitchen").
name: kitchen_microwave
description: Grasp the microwave's handle with the Franka's gripper and swing its door open to the benchmark's 0.75 rad.
scene:
  franka_kitchen:               # gymnasium-robotics' kitchen_env_model.xml, read from the installed package
    joints: [microwave]         # the element joints left free (every other element is fixed)
    contact: [microdoorroot]    # the bodies whose collision geoms the finger pads touch
    timestep: 0.008             # s, the physics step (the benchmark's is 0.002)
    iterations: 4               # constraint solver iterations per physics step (MJX: chained passes)
robot: franka_kitchen
home: [0.625, 0.659, 0.472, -1.625, -1.002, 0.854, 1.371, 0.040, 0.040]   # demos.ready_posture (margin 0.3 rad)
base_body: microwave            # Δs moves the microwave
substeps: 5                     # control step 40 ms
benchmark: microwave            # judged by the benchmark's rule too (OBS_ELEMENT_GOALS, BONUS_THRESH)
object_joint: microwave
unit: deg
initial: 0.0
goal: -42.9718                  # -0.75 rad, the benchmark's goal
success_threshold: 17.1887      # 0.3 rad, the benchmark's BONUS_THRESH
bounds:                         # kitchen.reach_bounds: 0.4 x (5 cm, 5 cm, 3 cm, 5°, 5°, 10°)
  low: [-0.02, -0.02, -0.012, -2 deg, -2 deg, -4 deg]
  high: [0.02, 0.02, 0.012, 2 deg, 2 deg, 4 deg]
vary: [dx, dy, dz, droll, dpitch, dyaw]
hard_target: [0.016, -0.016, 0, 0, 0, 3.2 deg]
steps: 80                       # 3.2 s: room for the script timed within the Franka's joint limits (fingers at 5 cm/s)
budget: 60                      # iterations N a run may spend: a kitchen gradient costs 1-4 s here, not 0.1
grasp:
  body: microdoorroot
  position: [0.475, -0.108, 0.08]     # on the handle bar, 8 cm above its middle
  approach: [0.0, 0.5, -0.8660254]    # toward the door, tilted 60 degrees down (reach)
  fingers: [1.0, 0.0, 0.0]            # the fingers close along the door, around the vertical bar
  follow: 0.0                         # the hand keeps its turn: the bar turns inside the closed fingers (the benchmark door then reaches 0.02 rad of its goal; at 0.3, 0.31)
  sweep: -0.85                        # rad: the door's angle at the end of the pull
  reach: 15
  close: 22
  sweep_step: 50
  standoff: 0.15
  open: 0.03                          # m a finger: 6 cm around the bar, closed at the hand's 5 cm/s by the sweep
camera: {lookat: [-0.6, 0.45, 1.9], distance: 1.6, azimuth: 60.0, elevation: -20.0}
