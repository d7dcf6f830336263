"""What a task is: `Task` and its parts (the robot's, the kitchen scene's, a grasp, waypoints, camera, ROS names).

A task is an MJCF scene (robot + articulated object on a fixed base body, `object_base`), the joint the
robot must move, its goal, the distance d that the paper reports (degrees for hinges, metres for
the drawer), a success threshold, the bounds of the task space Δs, and the scripted waypoints
from which its source demonstration is made (or a recorded source bag). Each task is a YAML file
next to its MJCF (:mod:`.task_file` reads it); the registry of tasks is :mod:`.registry`.

Δs = (dx, dy, dz, droll, dpitch, dyaw): metres and radians (REP 103), the object base's pose
change relative to its source pose, translation in the world frame, rotation about the base
origin (R = Rz(yaw) Ry(pitch) Rx(roll) applied before the source orientation). In a task file an
angle may also be written in degrees, as `"15 deg"`.

A task may also have shape parameters σ (:class:`ShapeParameter`, the task file's `shape`): its
object's geometry changed from the source object's (σ = 0) by affine edits of named geoms and
bodies. A task point is then x = (Δs, σ), 6 + k numbers, source at 0; a task without shape
parameters has k = 0 and its points are Δs alone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ros_difftransfer.tasks.paths import ASSETS_DIR, BAGS_DIR, kitchen_model_path
from ros_difftransfer.tasks.robots import PANDA_ARM, Robot

DEG = math.pi / 180.0
#: The names of Δs's six numbers, in order.
DELTA_NAMES = ("dx", "dy", "dz", "droll", "dpitch", "dyaw")


@dataclass(frozen=True)
class KitchenScene:
    """How a task's scene is made from Franka Kitchen's `kitchen_env_model.xml` (the installed
    gymnasium-robotics package; :mod:`ros_difftransfer.engine.kitchen_scene` builds it): which element joints
    stay free (the others are fixed where they are), which bodies' collision geoms the gripper's
    finger pads touch (every other contact is off), the physics step and the solver passes."""

    joints: tuple[str, ...]
    contact: tuple[str, ...]
    timestep: float
    iterations: int
    #: Which of each finger's 13 collision geoms touch (0-11 its pad capsules, tip first in pairs,
    #: 12 the box at its base); all of them when empty.
    pads: tuple[int, ...] = ()
    #: The pads also touch every body with a collision geom within this many metres of the
    #: `contact` bodies' (the neighbours a gripper can strike: the knobs beside a switch).
    near: float = 0.0
    #: The hand's boxes and every finger pad touch the neighbours too, not only the fingertips: a
    #: transfer beside them must see the hand strike them (the boxes are fatter than the hand's
    #: mesh, so they keep a margin). The boxes then do not touch the element: fatter than the
    #: hand, they would push it where the real hand misses it.
    guard: bool = False


@dataclass(frozen=True)
class Grasp:
    """A gripper demonstration: a grasp frame fixed on the handle's body, swept with the object joint.

    With `ready_step` > 0 the arm first moves in a straight line in joint space from the task's
    `home` to its ready posture, the gripper `standoff` m back along its approach axis from the
    grasp (IK seeded from `ready`, the arm's seven joints), reached at step `ready_step`; with 0
    it starts there (the task's `home` is then the ready posture). It moves in by step `reach`,
    closes its fingers by step `close`, then follows the frame as the object joint goes from its
    initial value to `sweep` (rad or m) by step `sweep_step`, and holds. `approach` and
    `fingers` are the gripper's axes in the body's frame; `follow` is how much of the handle's
    rotation the gripper's orientation follows (1: all of it)."""

    body: str
    position: tuple[float, float, float]
    approach: tuple[float, float, float]
    fingers: tuple[float, float, float]
    sweep: float
    reach: int
    close: int
    sweep_step: int
    standoff: float = 0.10
    follow: float = 1.0
    open: float = 0.04
    closed: float = 0.0
    ready: tuple[float, ...] = ()
    ready_step: int = 0


@dataclass(frozen=True)
class Waypoint:
    """A fingertip target in the object's base frame, reached at control step `step`."""

    step: int
    position: tuple[float, float, float]
    frame: str = "object"  # "object": moves with Δs; "world": fixed (e.g. a retreat pose)


@dataclass(frozen=True)
class Camera:
    """The fixed camera of a task's renders: MuJoCo's free camera, looking at `lookat` (m, world)
    from `distance` m, at `azimuth` and `elevation` degrees."""

    lookat: tuple[float, float, float] = (0.4, 0.0, 0.25)
    distance: float = 1.6
    azimuth: float = 60.0
    elevation: float = -25.0


@dataclass(frozen=True)
class RosFrame:
    """How a robot's ROS graph names a task's things (the task file's ``ros`` field).

    ``frame`` is the frame a target pose (geometry_msgs/PoseStamped) is given in;
    ``source_position`` / ``source_orientation`` (x, y, z, w) are the object base's pose in that
    frame at Δs = 0 (None: its pose in the scene's world, and ``frame`` is that world). A target
    pose becomes Δs through them (pose.delta_of_pose). ``joint_names`` are the robot's names for
    the task's actuated joints, in their order (empty: the model's), as a JointTrajectory carries
    them to ros2_control."""

    frame: str = "world"
    source_position: tuple[float, float, float] | None = None
    source_orientation: tuple[float, float, float, float] | None = None
    joint_names: tuple[str, ...] = ()


@dataclass(frozen=True)
class ShapeEffect:
    """One affine edit of a shape parameter: `field` ("size" or "pos") of the geom or body `name`
    (`kind`: "geom" or "body") += `coefficients` × σ, in the compiled model's terms (a capsule
    written with fromto: its pos and size, size[1] its half-length)."""

    kind: str
    name: str
    field: str
    coefficients: tuple[float, float, float]

    def apply(self, thing: Any, value: float) -> None:
        """Edit `thing` (a MuJoCo spec's geom or body) by this effect at σ = `value`."""
        old = np.asarray(getattr(thing, self.field), float)
        setattr(thing, self.field, old + np.asarray(self.coefficients) * value)


@dataclass(frozen=True)
class ShapeParameter:
    """A named change σ of the object's shape from the source object (σ = 0), in `unit` (m),
    within [`low`, `high`] (which hold 0); `effects` are what it moves or resizes; `hard_target`
    is its value at the task's default target; `scale` is how much of it is 1 of the scaled
    task-space norm (default 0.1 m, as 10 cm of Δs)."""

    name: str
    unit: str
    low: float
    high: float
    description: str
    effects: tuple[ShapeEffect, ...]
    hard_target: float = 0.0
    scale: float = 0.1


@dataclass(frozen=True)
class Task:
    """One manipulation task: scene, manipulated joint, goal and task space."""

    name: str
    scene: str
    object_joint: str
    unit: str  # "deg" (hinge) or "m" (slide)
    initial: float  # object joint value at t=0, task unit
    goal: float  # object joint goal, task unit
    success_threshold: float  # success iff |q_T - goal| <= this, task unit
    bounds_low: tuple[float, ...]
    bounds_high: tuple[float, ...]
    hard_target: tuple[float, ...]  # default target (Δs, then σ): the source actions never touch the object there
    steps: int  # T control steps
    # transferStep's default Adam step, in joint-target radians per knot: a step that moves the
    # fingertip further than the contact it relies on loses the object (zero gradient).
    learning_rate: float = 0.02
    waypoints: tuple[Waypoint, ...] = field(default=())
    description: str = ""
    camera: Camera = field(default_factory=Camera)
    robot: Robot = PANDA_ARM
    base_body: str = "object_base"  # the body that Δs moves
    substeps: int = 1  # physics steps per control step (the control step is substeps x the scene's timestep)
    kitchen: KitchenScene | None = None  # the scene is made from Franka Kitchen's model (not the `scene` file)
    benchmark: str | None = (
        None  # the element of the benchmark's own success check (Franka Kitchen's OBS_ELEMENT_GOALS)
    )
    grasp: Grasp | None = None  # a gripper demonstration (instead of fingertip waypoints)
    vary: tuple[int, ...] = (0, 1, 5)  # the Δs dimensions that random targets vary (RLBench's: x, y, yaw)
    budget: int = 0  # a run's iteration budget N when the run sets none (0: PathSearchConfig's)
    scene_dir: Path | None = None  # where `scene` is; None: ASSETS_DIR (the built-in tasks)
    source_bag_path: Path | None = None  # the source demonstration; None: BAGS_DIR/<name>_source
    task_file: Path | None = field(default=None, compare=False)  # the YAML file it was loaded from
    ros: RosFrame = field(default_factory=RosFrame)  # target-pose frame, source pose, the robot's joint names
    shape: tuple[ShapeParameter, ...] = ()  # the object's shape parameters σ (none: pose transfer only)

    @property
    def scene_path(self) -> Path:
        if self.kitchen is not None:
            return kitchen_model_path()
        return (ASSETS_DIR if self.scene_dir is None else self.scene_dir) / self.scene

    @property
    def label(self) -> str:
        """How tables name the task: its name's words, capitalised ("Close Grill")."""
        return " ".join(word.capitalize() for word in self.name.split("_"))

    @property
    def joint_names(self) -> list[str]:
        """The robot's actuated joints: the columns of the task's action sequences."""
        return list(self.robot.joints)

    @property
    def robot_joint_names(self) -> list[str]:
        """The robot's names for the actuated joints: the task file's ``ros.joint_names``, else the model's."""
        return list(self.ros.joint_names) or self.joint_names

    @property
    def home(self) -> np.ndarray:
        """The robot's joint positions at t = 0."""
        return np.asarray(self.robot.home, float)

    @property
    def moves_robot(self) -> bool:
        """Whether Δs moves the robot's mount (its docking error) instead of the object: the
        object's frame is then the world's."""
        return bool(self.robot.mount) and self.base_body == self.robot.mount

    @property
    def source_bag(self) -> Path:
        return BAGS_DIR / f"{self.name}_source" if self.source_bag_path is None else self.source_bag_path

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The task space's bounds (low, high): Δs's six, then each shape parameter's."""
        low = [*self.bounds_low, *(p.low for p in self.shape)]
        high = [*self.bounds_high, *(p.high for p in self.shape)]
        return np.asarray(low, float), np.asarray(high, float)

    @property
    def shape_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.shape)

    @property
    def point_names(self) -> tuple[str, ...]:
        """The names of a task point's numbers: Δs's six, then the shape parameters'."""
        return DELTA_NAMES + self.shape_names

    @property
    def dim(self) -> int:
        """A task point's length, 6 + k (k shape parameters)."""
        return 6 + len(self.shape)

    def to_unit(self, q: float | np.ndarray) -> float | np.ndarray:
        """Object joint value (rad or m) in the task's unit (deg or m)."""
        return q / DEG if self.unit == "deg" else q

    def from_unit(self, v: float) -> float:
        return v * DEG if self.unit == "deg" else v

    def distance(self, q_final: float) -> float:
        """The paper's d: |final object joint - goal| in the task's unit."""
        return float(abs(self.to_unit(q_final) - self.goal))

    def succeeded(self, q_final: float) -> bool:
        return self.distance(q_final) <= self.success_threshold


def validate_delta(task: Task, delta: object) -> np.ndarray:
    """A task point (Δs, then σ) as a float64 (6 + k,) array inside the task's bounds, or
    ValueError saying what is wrong. Δs alone (6 values) is taken as the source shape, σ = 0."""
    k = len(task.shape)
    shape = f" + {k} shape values ({' '.join(task.shape_names)})" if k else ""
    try:
        arr = np.asarray(delta, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"Δs must be 6 numbers (dx dy dz droll dpitch dyaw){shape}, got {delta!r}") from None
    if k and arr.shape == (6,):
        arr = np.concatenate([arr, np.zeros(k)])
    if arr.shape != (task.dim,):
        raise ValueError(f"Δs must have 6 values (dx dy dz [m] droll dpitch dyaw [rad]){shape}, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"Δs must be finite, got {arr.tolist()}")
    low, high = task.bounds
    names = task.point_names
    bad = [i for i in range(task.dim) if not low[i] - 1e-12 <= arr[i] <= high[i] + 1e-12]
    if bad:
        parts = [f"{names[i]}={arr[i]:.4g} not in [{low[i]:.4g}, {high[i]:.4g}]" for i in bad]
        what = "Δs" if all(i < 6 for i in bad) else "the target"
        raise ValueError(f"{what} outside the bounds of task {task.name}: " + "; ".join(parts))
    return arr


class ShapeError(ValueError):
    """A target shape :func:`shape_point` refuses: what is wrong (its text, which names no field:
    the caller knows how its user gave the shape), and where. `where` is "task" (the task has no
    shape parameters), "count" (not one value per name), "name" or "value" (the pair at `index`
    of the names and values)."""

    def __init__(
        self, message: str, where: Literal["task", "count", "name", "value"], index: int | None = None
    ) -> None:
        super().__init__(message)
        self.where = where
        self.index = index


def shape_point(task: Task, names: Sequence[str], values: Sequence[float] | np.ndarray) -> np.ndarray:
    """A target shape σ (k float64 values, the task's parameters in order; 0 where a parameter is
    not named) from parallel names and values, or ShapeError: a name the task does not have or
    one given twice, not one value per name, a value not finite or outside its parameter's
    bounds. Both empty: the source shape. The command line's ``--shape`` and a request's shape
    fields both come through here, so that they refuse the same targets."""
    flat = np.asarray(values, dtype=float).reshape(-1)
    sigma = np.zeros(len(task.shape))
    if not len(names) and flat.size == 0:
        return sigma
    if not task.shape:
        raise ShapeError(f"task {task.name} has no shape parameters", "task")
    if flat.size != len(names):
        raise ShapeError(f"{flat.size} values for the {len(names)} names", "count")
    seen: set[str] = set()
    for i, (name, value) in enumerate(zip(names, flat, strict=True)):
        if name not in task.shape_names:
            known = f"(its parameters: {', '.join(task.shape_names)})"
            raise ShapeError(f"task {task.name} has no shape parameter {short(name)} {known}", "name", i)
        if name in seen:
            raise ShapeError(f"{name} is given twice", "name", i)
        seen.add(name)
        j = task.shape_names.index(name)
        p = task.shape[j]
        if not math.isfinite(value) or not p.low - 1e-12 <= value <= p.high + 1e-12:
            raise ShapeError(f"{name}={value:.4g} not in [{p.low:.4g}, {p.high:.4g}] {p.unit}", "value", i)
        sigma[j] = value
    return sigma


#: Longest echo of a user's value in a refusal (:func:`short`).
ECHO_LIMIT = 200


def short(value: object, limit: int = ECHO_LIMIT) -> str:
    """``repr(value)`` cut to ``limit`` characters (saying how long it was): what a refusal echoes
    of what it was sent, here and in the nodes' answers."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"
