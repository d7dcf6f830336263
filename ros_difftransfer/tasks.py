"""The task registry: the paper's four articulated-object tasks and their task spaces.

A task is an MJCF scene (robot + articulated object on a fixed base body, `object_base`), the joint the
robot must move, its goal, the distance d that the paper reports (degrees for hinges, metres for
the drawer), a success threshold, the bounds of the task space Δs, and the scripted waypoints
from which its source demonstration is made.

Δs = (dx, dy, dz, droll, dpitch, dyaw): metres and radians (REP 103), the object base's pose
change relative to its source pose, translation in the world frame, rotation about the base
origin (R = Rz(yaw) Ry(pitch) Rx(roll) applied before the source orientation).
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

ASSETS_DIR = Path(__file__).resolve().parents[1] / "assets"
BAGS_DIR = Path(__file__).resolve().parents[1] / "bags"

ROBOT_JOINTS: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
ROBOT_HOME: tuple[float, ...] = (0.0, -0.5, 0.0, -2.4, 0.0, 1.9, 0.785)

DEG = math.pi / 180.0


@dataclass(frozen=True)
class Waypoint:
    """A fingertip target in the object's base frame, reached at control step `step`."""

    step: int
    position: tuple[float, float, float]
    frame: str = "object"  # "object": moves with Δs; "world": fixed (e.g. a retreat pose)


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
    hard_target: tuple[float, ...]  # default target: the source actions never touch the object there
    steps: int  # T control steps
    # transferStep's default Adam step, in joint-target radians per knot: a step that moves the
    # fingertip further than the contact it relies on loses the object (zero gradient).
    learning_rate: float = 0.02
    waypoints: tuple[Waypoint, ...] = field(default=())
    description: str = ""

    @property
    def scene_path(self) -> Path:
        return ASSETS_DIR / self.scene

    @property
    def source_bag(self) -> Path:
        return BAGS_DIR / f"{self.name}_source"

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.bounds_low, float), np.asarray(self.bounds_high, float)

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


def scene_sha256(task: Task) -> str:
    """Hash of the scene file and every file it includes, so a replay can check its model."""
    h = hashlib.sha256()
    pending = [task.scene_path]
    seen: set[Path] = set()
    while pending:
        path = pending.pop(0)
        if path in seen:
            continue
        seen.add(path)
        text = path.read_bytes()
        h.update(path.name.encode() + b"\0" + text)
        pending += [path.parent / inc for inc in re.findall(rb'<include\s+file="([^"]+)"', text) for inc in [inc.decode()]]
    return h.hexdigest()


def arc(hinge: tuple[float, float, float], axis: str, radius_vec: tuple[float, float, float],
        angles_deg: tuple[float, ...], steps: tuple[int, ...]) -> tuple[Waypoint, ...]:
    """Waypoints on a circle about a hinge: `radius_vec` turned by each angle about `axis`."""
    return tuple(
        Waypoint(s, tuple(float(v) for v in np.asarray(hinge) + Rotation.from_euler(axis, a, degrees=True).apply(radius_vec)))
        for a, s in zip(angles_deg, steps)
    )


def _bounds(xy: float, z: float, roll_pitch: float, yaw: tuple[float, float]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    low = (-xy, -xy, -z, -roll_pitch, -roll_pitch, yaw[0] * DEG)
    high = (xy, xy, z, roll_pitch, roll_pitch, yaw[1] * DEG)
    return low, high


_GRILL_LOW, _GRILL_HIGH = _bounds(0.15, 0.05, 5 * DEG, (-90, 90))

TASKS: dict[str, Task] = {}


def register(task: Task) -> Task:
    TASKS[task.name] = task
    return task


register(Task(
    name="close_grill",
    scene="close_grill.xml",
    object_joint="lid_hinge",
    unit="deg",
    initial=60.0,
    goal=0.0,
    success_threshold=5.0,
    bounds_low=_GRILL_LOW,
    bounds_high=_GRILL_HIGH,
    hard_target=(0.12, -0.12, 0.0, 0.0, 0.0, -30 * DEG),
    steps=150,
    waypoints=(
        Waypoint(20, (-0.05, 0.0, 0.40)),
        Waypoint(38, (0.12, 0.0, 0.40)),
        *arc((0.13, 0.0, 0.07), "y", (-0.2, 0.0, 0.09), (70.0,), (50,)),
        *arc((0.13, 0.0, 0.07), "y", (-0.2, 0.0, 0.033),
             (64.0, 55.0, 45.0, 35.0, 25.0, 15.0, 5.0, -3.0), (60, 68, 76, 84, 92, 100, 110, 122)),
    ),
    description="Close the open lid of a grill (hinge at its back edge) by pushing it down.",
))

_CLOCK_HINGE = (-0.07, 0.0, 0.0)
register(Task(
    name="change_clock",
    scene="change_clock.xml",
    object_joint="hand_hinge",
    unit="deg",
    initial=0.0,
    goal=60.0,
    success_threshold=5.0,
    bounds_low=_bounds(0.15, 0.05, 5 * DEG, (0, 72))[0],
    bounds_high=_bounds(0.15, 0.05, 5 * DEG, (0, 72))[1],
    hard_target=(0.06, -0.06, 0.0, 0.0, 0.0, 12 * DEG),
    steps=150,
    waypoints=(
        *arc((-0.18, 0.0, 0.0), "x", (0.0, 0.0, 0.09), (-20.0,), (30,)),
        *arc(_CLOCK_HINGE, "x", (0.0, 0.0, 0.09), (-20.0, -10.0, 5.0, 20.0, 35.0, 41.0, 30.0), (45, 55, 67, 79, 91, 101, 110)),
        *arc((-0.18, 0.0, 0.0), "x", (0.0, 0.0, 0.09), (30.0,), (124,)),
    ),
    description="Turn a clock's hand from 12 to 2 o'clock by pushing its side.",
))

_DOOR_HINGE = (0.0, 0.25, 0.0)
register(Task(
    name="open_door",
    scene="open_door.xml",
    object_joint="door_hinge",
    unit="deg",
    initial=0.0,
    goal=30.0,
    success_threshold=5.0,
    bounds_low=_bounds(0.15, 0.05, 5 * DEG, (-45, 45))[0],
    bounds_high=_bounds(0.15, 0.05, 5 * DEG, (-45, 45))[1],
    hard_target=(0.0, 0.12, 0.0, 0.0, 0.0, 15 * DEG),
    steps=150,
    waypoints=(
        *arc(_DOOR_HINGE, "z", (-0.10, -0.40, 0.0), (0.0,), (35,)),
        *arc(_DOOR_HINGE, "z", (-0.03, -0.40, 0.0), (-2.0, 8.0, 18.0, 26.0, 30.0), (50, 65, 80, 95, 108)),
        *arc(_DOOR_HINGE, "z", (-0.10, -0.40, 0.0), (30.0,), (125,)),
    ),
    description="Push a door (hinged on its left edge, with a handle) open to 30 degrees.",
))

register(Task(
    name="open_drawer",
    scene="open_drawer.xml",
    object_joint="drawer_middle_slide",
    unit="m",
    initial=0.0,
    goal=0.15,
    success_threshold=0.02,
    bounds_low=_bounds(0.15, 0.05, 5 * DEG, (-45, 45))[0],
    bounds_high=_bounds(0.15, 0.05, 5 * DEG, (-45, 45))[1],
    hard_target=(-0.03, 0.03, 0.0, 0.0, 0.0, 30 * DEG),
    steps=150,
    learning_rate=0.005,  # at 0.02 the first step pulls the fingertip out from behind the handle
    waypoints=(
        Waypoint(30, (-0.232, 0.0, 0.10)),
        Waypoint(45, (-0.232, 0.0, 0.0)),
        Waypoint(60, (-0.30, 0.0, 0.0)),
        Waypoint(75, (-0.35, 0.0, 0.0)),
        Waypoint(90, (-0.39, 0.0, 0.0)),
        Waypoint(105, (-0.415, 0.0, 0.0)),
        Waypoint(112, (-0.415, 0.0, 0.0)),
        Waypoint(125, (-0.40, 0.0, 0.10)),
    ),
    description="Hook the handle of the middle of three drawers and pull it out 15 cm.",
))

TASK_NAMES: tuple[str, ...] = tuple(TASKS)


def get_task(name: str) -> Task:
    """The registered task `name`; a clear error listing the known tasks otherwise."""
    try:
        return TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r}: choose one of {', '.join(TASKS)}") from None


def validate_delta(task: Task, delta: object) -> np.ndarray:
    """Δs as a float64 (6,) array inside the task's bounds, or ValueError saying what is wrong."""
    try:
        arr = np.asarray(delta, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"Δs must be 6 numbers (dx dy dz droll dpitch dyaw), got {delta!r}") from None
    if arr.shape != (6,):
        raise ValueError(f"Δs must have 6 values (dx dy dz [m] droll dpitch dyaw [rad]), got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"Δs must be finite, got {arr.tolist()}")
    low, high = task.bounds
    bad = [i for i in range(6) if not low[i] - 1e-12 <= arr[i] <= high[i] + 1e-12]
    if bad:
        names = ("dx", "dy", "dz", "droll", "dpitch", "dyaw")
        parts = [f"{names[i]}={arr[i]:.4g} not in [{low[i]:.4g}, {high[i]:.4g}]" for i in bad]
        raise ValueError(f"Δs outside the bounds of task {task.name}: " + "; ".join(parts))
    return arr
