"""The robots a task can name (`robot:` in its task file): their actuated joints, start posture,
tip and joint limits."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ros_difftransfer.tasks.limits import JointLimits

ROBOT_JOINTS: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
ROBOT_HOME: tuple[float, ...] = (0.0, -0.5, 0.0, -2.4, 0.0, 1.9, 0.785)

#: The Franka Panda's arm joints as Franka publishes them (FCI documentation, "Robot and
#: interface specifications"; the constants libfranka enforces): position range (rad), velocity
#: (rad/s), acceleration (rad/s²) and jerk (rad/s³) per joint.
PANDA_LOW = (-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973)
PANDA_HIGH = (2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973)
PANDA_VELOCITY = (2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100)
PANDA_ACCELERATION = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)
PANDA_JERK = (7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0)

#: The Franka Hand's fingers: 0-4 cm each at up to 5 cm/s (Franka's specification). Franka
#: publishes no acceleration or jerk for them; 0.5 m/s² (full speed within 0.1 s) and 50 m/s³
#: are this package's choice, within what its limit filter needs at a 40 ms control step.
FINGER_LOW, FINGER_HIGH = (0.0, 0.0), (0.04, 0.04)
FINGER_VELOCITY, FINGER_ACCELERATION, FINGER_JERK = (0.05, 0.05), (0.5, 0.5), (50.0, 50.0)


@dataclass(frozen=True)
class Robot:
    """The robot of a task: its actuated joints in the order of the actuators (the columns of
    an action sequence), their positions at t = 0, the site that demonstrations place, and the
    limits every action sequence it is given must keep (:mod:`.limits`)."""

    name: str
    joints: tuple[str, ...]
    home: tuple[float, ...]
    tip_site: str
    limits: JointLimits
    #: Per actuator, the size of an optimiser's step relative to an arm joint's radian (the
    #: knot offsets are multiplied by it): a finger's whole stroke is 4 cm, so a radian-sized
    #: step would throw the gripper open or shut.
    action_scale: tuple[float, ...] = ()
    #: The body the robot's base hangs from ('' for none named): a task whose Δs moves it
    #: (`Task.moves_robot`) has the robot docked with that pose error, the scene staying put.
    mount: str = ""
    #: How many of the last joints are the gripper's fingers: contacts push them open against
    #: their actuators, so their simulated motion is reported apart from the arm's.
    fingers: int = 0

    def __post_init__(self) -> None:
        if len(self.limits.low) != len(self.joints):
            raise ValueError(f"robot {self.name}: {len(self.joints)} joints but limits for {len(self.limits.low)}")
        if not 0 <= self.fingers < len(self.joints):
            raise ValueError(f"robot {self.name}: {self.fingers} fingers of {len(self.joints)} joints")

    @property
    def arm(self) -> slice:
        """The arm's joints among the actuated ones (all but the fingers)."""
        return slice(0, len(self.joints) - self.fingers)

    @property
    def scale(self) -> np.ndarray:
        return np.asarray(self.action_scale or (1.0,) * len(self.joints), float)


#: The mesh-free 7-joint arm of the paper's scenes (assets/panda_arm.xml, whose joint ranges are
#: the Panda's), a sphere fingertip, with the Panda's published limits.
PANDA_ARM = Robot(
    "panda_arm",
    ROBOT_JOINTS,
    ROBOT_HOME,
    "fingertip",
    JointLimits(PANDA_LOW, PANDA_HIGH, PANDA_VELOCITY, PANDA_ACCELERATION, PANDA_JERK),
)


#: Franka Kitchen's Franka Panda: seven arm joints and the gripper's two fingers (slides of
#: 0-4 cm), in the order of the benchmark's nine position actuators. Its start posture is the
#: benchmark's own (`KitchenEnv`'s `init_qpos`, its first nine values) inside the model's joint
#: ranges: joint 2 at -1.7628 for -1.76849 and the first finger at 0.04 for 0.0479, the only
#: values outside (`tests/tasks/test_robots.py` reads them from the installed package). Its
#: position limits are the benchmark model's joint ranges, which the simulation enforces: the
#: published ones but for joint 4's upper end (-0.4 rad, not -0.07) and joint 6, whose zero the
#: model puts 1.63 rad from Franka's ([-1.6573, 2.1127]); velocity, acceleration and jerk are
#: the published ones. Its base hangs from the kitchen's `panda0_mount` (`kitchen_scene.MOUNT`).
FRANKA_KITCHEN = Robot(
    "franka_kitchen",
    tuple(f"robot:panda0_joint{i}" for i in range(1, 8)) + ("robot:panda0_finger_joint1", "robot:panda0_finger_joint2"),
    (0.148388023, -1.7628, 1.84390296, -2.4768576, 0.260252026, 0.712533105, 1.59515394, 0.04, 0.0371350919),
    "end_effector",
    JointLimits(
        (-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -1.6573, -2.8973) + FINGER_LOW,
        (2.8973, 1.7628, 2.8973, -0.4, 2.8973, 2.1127, 2.8973) + FINGER_HIGH,
        PANDA_VELOCITY + FINGER_VELOCITY,
        PANDA_ACCELERATION + FINGER_ACCELERATION,
        PANDA_JERK + FINGER_JERK,
    ),
    (1.0,) * 7 + (0.05, 0.05),
    "panda0_mount",
    fingers=2,
)
ROBOTS: dict[str, Robot] = {r.name: r for r in (PANDA_ARM, FRANKA_KITCHEN)}
