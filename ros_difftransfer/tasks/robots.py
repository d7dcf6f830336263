"""The robots a task can name (`robot:` in its task file): their actuated joints, start posture and tip."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ROBOT_JOINTS: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
ROBOT_HOME: tuple[float, ...] = (0.0, -0.5, 0.0, -2.4, 0.0, 1.9, 0.785)


@dataclass(frozen=True)
class Robot:
    """The robot of a task: its actuated joints in the order of the actuators (the columns of
    an action sequence), their positions at t = 0, and the site that demonstrations place."""

    name: str
    joints: tuple[str, ...]
    home: tuple[float, ...]
    tip_site: str
    #: Per actuator, the size of an optimiser's step relative to an arm joint's radian (the
    #: knot offsets are multiplied by it): a finger's whole stroke is 4 cm, so a radian-sized
    #: step would throw the gripper open or shut.
    action_scale: tuple[float, ...] = ()

    @property
    def scale(self) -> np.ndarray:
        return np.asarray(self.action_scale or (1.0,) * len(self.joints), float)


#: The mesh-free 7-joint arm of the paper's scenes (assets/panda_arm.xml), a sphere fingertip.
PANDA_ARM = Robot("panda_arm", ROBOT_JOINTS, ROBOT_HOME, "fingertip")


#: Franka Kitchen's Franka Panda: seven arm joints and the gripper's two fingers (slides of
#: 0-4 cm), in the order of the benchmark's nine position actuators. Its start posture is the
#: task's (`home` in the task file).
FRANKA_KITCHEN = Robot(
    "franka_kitchen",
    tuple(f"robot:panda0_joint{i}" for i in range(1, 8)) + ("robot:panda0_finger_joint1", "robot:panda0_finger_joint2"),
    (0.148, -1.768, 1.844, -2.477, 0.260, 0.713, 1.595, 0.04, 0.04),
    "end_effector",
    (1.0,) * 7 + (0.05, 0.05),
)
ROBOTS: dict[str, Robot] = {r.name: r for r in (PANDA_ARM, FRANKA_KITCHEN)}
