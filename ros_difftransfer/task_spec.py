"""What a task is (`Task` and its parts) and how a task file makes one (`load_task_file`).

A task is an MJCF scene (robot + articulated object on a fixed base body, `object_base`), the joint the
robot must move, its goal, the distance d that the paper reports (degrees for hinges, metres for
the drawer), a success threshold, the bounds of the task space Δs, and the scripted waypoints
from which its source demonstration is made (or a recorded source bag). Each task is a YAML file
next to its MJCF; :func:`load_task_file` refuses a bad file with one line that names the field.
The registry of tasks is :mod:`ros_difftransfer.tasks`.

Δs = (dx, dy, dz, droll, dpitch, dyaw): metres and radians (REP 103), the object base's pose
change relative to its source pose, translation in the world frame, rotation about the base
origin (R = Rz(yaw) Ry(pitch) Rx(roll) applied before the source orientation). In a task file an
angle may also be written in degrees, as `"15 deg"`.
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

ASSETS_DIR = Path(__file__).resolve().parents[1] / "assets"
BAGS_DIR = Path(__file__).resolve().parents[1] / "bags"

ROBOT_JOINTS: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
ROBOT_HOME: tuple[float, ...] = (0.0, -0.5, 0.0, -2.4, 0.0, 1.9, 0.785)

DEG = math.pi / 180.0

#: The paper's four tasks (assets/panda_arm.xml's arm, a sphere fingertip, frictionless contact).
PAPER_TASKS: tuple[str, ...] = ("close_grill", "change_clock", "open_door", "open_drawer")
#: Franka Kitchen's elements, the Franka Panda with its gripper (scenes from gymnasium-robotics).
KITCHEN_TASKS: tuple[str, ...] = ("kitchen_microwave", "kitchen_slide_cabinet", "kitchen_light_switch",
                                  "kitchen_knob")
#: The built-in tasks, in this order: each is assets/<name>.yaml.
BUILTIN_TASKS: tuple[str, ...] = PAPER_TASKS + KITCHEN_TASKS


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


@dataclass(frozen=True)
class KitchenScene:
    """How a task's scene is made from Franka Kitchen's `kitchen_env_model.xml` (the installed
    gymnasium-robotics package; :mod:`ros_difftransfer.kitchen` builds it): which element joints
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


@dataclass(frozen=True)
class Grasp:
    """A gripper demonstration: a grasp frame fixed on the handle's body, swept with the object joint.

    The gripper starts `standoff` m back along its approach axis (its start posture is the task's
    `home`), moves in by step `reach`, closes its fingers by step `close`, then follows the frame
    as the object joint goes from its initial value to `sweep` (rad or m) by step `sweep_step`,
    and holds. `approach` and `fingers` are the gripper's axes in the body's frame; `follow` is how
    much of the handle's rotation the gripper's orientation follows (1: all of it)."""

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
    camera: Camera = field(default_factory=Camera)
    robot: Robot = PANDA_ARM
    base_body: str = "object_base"  # the body that Δs moves
    substeps: int = 1  # physics steps per control step (the control step is substeps x the scene's timestep)
    kitchen: KitchenScene | None = None  # the scene is made from Franka Kitchen's model (not the `scene` file)
    benchmark: str | None = None  # the element of the benchmark's own success check (Franka Kitchen's OBS_ELEMENT_GOALS)
    grasp: Grasp | None = None  # a gripper demonstration (instead of fingertip waypoints)
    vary: tuple[int, ...] = (0, 1, 5)  # the Δs dimensions that random targets vary (RLBench's: x, y, yaw)
    budget: int = 0  # a run's iteration budget N when the run sets none (0: PathSearchConfig's)
    scene_dir: Path | None = None  # where `scene` is; None: ASSETS_DIR (the built-in tasks)
    source_bag_path: Path | None = None  # the source demonstration; None: BAGS_DIR/<name>_source
    task_file: Path | None = field(default=None, compare=False)  # the YAML file it was loaded from
    ros: RosFrame = field(default_factory=RosFrame)  # target-pose frame, source pose, the robot's joint names

    @property
    def scene_path(self) -> Path:
        if self.kitchen is not None:
            from ros_difftransfer.kitchen import model_path

            return model_path()
        return (ASSETS_DIR if self.scene_dir is None else self.scene_dir) / self.scene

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
    def source_bag(self) -> Path:
        return BAGS_DIR / f"{self.name}_source" if self.source_bag_path is None else self.source_bag_path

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
    """Hash of the scene file and every file it includes, so a replay can check its model; a
    kitchen scene's also covers how it is made from the benchmark's model (`KitchenScene`)."""
    h = hashlib.sha256()
    if task.kitchen is not None:
        h.update(repr((task.kitchen, task.base_body, task.robot.joints)).encode())
    pending = [task.scene_path]
    seen: set[Path] = set()
    while pending:
        path = pending.pop(0)
        if path in seen:
            continue
        seen.add(path)
        text = path.read_bytes()
        h.update(path.name.encode() + b"\0" + text)
        pending += [(path.parent / inc.decode()).resolve() for inc in re.findall(rb'<include\s+file="([^"]+)"', text)]
    return h.hexdigest()


def arc(hinge: tuple[float, float, float], axis: str, radius_vec: tuple[float, float, float],
        angles_deg: tuple[float, ...], steps: tuple[int, ...]) -> tuple[Waypoint, ...]:
    """Waypoints on a circle about a hinge: `radius_vec` turned by each angle about `axis`."""
    return tuple(
        Waypoint(s, tuple(float(v) for v in np.asarray(hinge) + Rotation.from_euler(axis, a, degrees=True).apply(radius_vec)))
        for a, s in zip(angles_deg, steps)
    )


# --------------------------------------------------------------------------- task files


class TaskFileError(ValueError):
    """A task file that does not make a task: the message names the file and the field."""


_REQUIRED = ("name", "scene", "object_joint", "unit", "initial", "goal", "success_threshold", "bounds",
             "hard_target", "steps")
_OPTIONAL = ("description", "learning_rate", "waypoints", "source_bag", "camera", "robot", "home", "base_body",
             "substeps", "benchmark", "grasp", "vary", "budget", "ros")
DELTA_NAMES = ("dx", "dy", "dz", "droll", "dpitch", "dyaw")
_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")


class _Fields:
    """Typed reads of one task file's fields; every failure is a TaskFileError naming the field."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def error(self, name: str, problem: str) -> TaskFileError:
        return TaskFileError(f"{self.path}: field '{name}': {problem}")

    def number(self, value: Any, name: str, *, angle: bool = False) -> float:
        """A finite number; with `angle`, also a string "N deg" (N degrees, in radians)."""
        if angle and isinstance(value, str):
            m = re.fullmatch(r"\s*([-+]?[0-9.]+(?:[eE][-+]?[0-9]+)?)\s*deg\s*", value)
            if m is None:
                raise self.error(name, f"must be a number in radians or a string like \"15 deg\", got {value!r}")
            return float(m.group(1)) * DEG
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.error(name, f"must be a finite number, got {value!r}")
        return float(value)

    def positive(self, value: Any, name: str) -> float:
        v = self.number(value, name)
        if v <= 0:
            raise self.error(name, f"must be > 0, got {value!r}")
        return v

    def integer(self, value: Any, name: str, low: int = 1) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise self.error(name, f"must be a whole number >= {low}, got {value!r}")
        return int(value)

    def text(self, value: Any, name: str) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.error(name, f"must be a non-empty string, got {value!r}")
        return value.strip()

    def vector(self, value: Any, name: str, n: int, *, angles: Iterable[int] = ()) -> tuple[float, ...]:
        """`n` numbers; those at the indices in `angles` may be written "N deg"."""
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise self.error(name, f"must be a list of {n} numbers, got {value!r}")
        angles = set(angles)
        return tuple(self.number(v, f"{name}[{i}]", angle=i in angles) for i, v in enumerate(value))

    def delta(self, value: Any, name: str) -> tuple[float, ...]:
        """A Δs: dx dy dz in metres, droll dpitch dyaw in radians or "N deg"."""
        if not isinstance(value, (list, tuple)) or len(value) != 6:
            raise self.error(name, f"must be 6 values ({' '.join(DELTA_NAMES)}), got {value!r}")
        return tuple(self.number(v, f"{name}.{DELTA_NAMES[i]}", angle=i >= 3) for i, v in enumerate(value))

    def mapping(self, value: Any, name: str, keys: Iterable[str], required: Iterable[str] = ()) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.error(name, f"must be a mapping, got {value!r}")
        keys = tuple(keys)
        for key in value:
            if key not in keys:
                raise self.error(f"{name}.{key}", f"unknown field (known: {', '.join(keys)})")
        for key in required:
            if key not in value:
                raise self.error(f"{name}.{key}", "missing")
        return value

    def kitchen(self, value: Any) -> KitchenScene:
        """`scene: {franka_kitchen: {joints, contact, timestep, iterations, pads, near}}`."""
        k = self.mapping(value, "scene.franka_kitchen", ("joints", "contact", "timestep", "iterations", "pads", "near"),
                         ("joints", "contact", "timestep", "iterations"))
        pads = k.get("pads", [])
        if not isinstance(pads, list) or any(isinstance(i, bool) or not isinstance(i, int) or not 0 <= i <= 12
                                             for i in pads):
            raise self.error("scene.franka_kitchen.pads", f"must be a list of indices 0-12, got {pads!r}")
        names = {}
        for key in ("joints", "contact"):
            v = k[key]
            if not isinstance(v, list) or not v or not all(isinstance(x, str) and x for x in v):
                raise self.error(f"scene.franka_kitchen.{key}", f"must be a non-empty list of names, got {v!r}")
            names[key] = tuple(v)
        return KitchenScene(names["joints"], names["contact"], self.positive(k["timestep"], "scene.franka_kitchen.timestep"),
                            self.integer(k["iterations"], "scene.franka_kitchen.iterations"), tuple(sorted(set(pads))),
                            self.positive(k["near"], "scene.franka_kitchen.near") if "near" in k else 0.0)

    def grasp(self, value: Any, steps: int) -> Grasp:
        keys = ("body", "position", "approach", "fingers", "sweep", "reach", "close", "sweep_step", "standoff",
                "follow", "open", "closed")
        g = self.mapping(value, "grasp", keys, keys[:8])
        approach = np.asarray(self.vector(g["approach"], "grasp.approach", 3))
        fingers = np.asarray(self.vector(g["fingers"], "grasp.fingers", 3))
        if not (np.isclose(np.linalg.norm(approach), 1, atol=1e-3) and np.isclose(np.linalg.norm(fingers), 1, atol=1e-3)
                and abs(approach @ fingers) < 1e-3):
            raise self.error("grasp.fingers", "approach and fingers must be orthogonal unit vectors")
        marks = [self.integer(g[k], f"grasp.{k}") for k in ("reach", "close", "sweep_step")]
        if not marks[0] < marks[1] < marks[2] <= steps:
            raise self.error("grasp.sweep_step", f"reach < close < sweep_step <= steps ({steps}) must hold, got {marks}")
        return Grasp(body=self.text(g["body"], "grasp.body"),
                     position=self.vector(g["position"], "grasp.position", 3),  # type: ignore[arg-type]
                     approach=tuple(approach), fingers=tuple(fingers),  # type: ignore[arg-type]
                     sweep=self.number(g["sweep"], "grasp.sweep"), reach=marks[0], close=marks[1], sweep_step=marks[2],
                     standoff=self.number(g.get("standoff", 0.10), "grasp.standoff"),
                     follow=self.number(g.get("follow", 1.0), "grasp.follow"),
                     open=self.number(g.get("open", 0.04), "grasp.open"),
                     closed=self.number(g.get("closed", 0.0), "grasp.closed"))

    def robot(self, value: Any, home: Any) -> Robot:
        """`robot: <name>` (one of ROBOTS), with an optional `home` posture of its joints."""
        if value not in ROBOTS:
            raise self.error("robot", f"must be one of {', '.join(ROBOTS)}, got {value!r}")
        robot = ROBOTS[value]
        if home is None:
            return robot
        return replace(robot, home=self.vector(home, "home", len(robot.joints)))

    def ros(self, value: Any, joints: int) -> RosFrame:
        """`ros: {frame, source_pose: {position, orientation}, joint_names}`."""
        r = self.mapping(value, "ros", ("frame", "source_pose", "joint_names"))
        frame = self.text(r.get("frame", "world"), "ros.frame")
        position = orientation = None
        if "source_pose" in r:
            p = self.mapping(r["source_pose"], "ros.source_pose", ("position", "orientation"), ("position", "orientation"))
            position = self.vector(p["position"], "ros.source_pose.position", 3)
            orientation = self.vector(p["orientation"], "ros.source_pose.orientation", 4)
            if not math.isclose(float(np.linalg.norm(orientation)), 1.0, abs_tol=1e-3):
                raise self.error("ros.source_pose.orientation", f"must be a unit quaternion (x, y, z, w), "
                                 f"its norm is {np.linalg.norm(orientation):.4g}")
        elif frame != "world":
            raise self.error("ros.source_pose", f"missing: poses in frame {frame!r} need the object base's pose in it")
        names = r.get("joint_names", [])
        if not isinstance(names, list) or not all(isinstance(n, str) and n for n in names) \
                or len(names) not in (0, joints) or len(set(names)) != len(names):
            raise self.error("ros.joint_names", f"must be {joints} distinct names (the robot's, in the order of "
                             f"the task's actuators), got {names!r}")
        return RosFrame(frame, position, orientation, tuple(names))  # type: ignore[arg-type]

    def vary(self, value: Any) -> tuple[int, ...]:
        if not isinstance(value, list) or not value or any(v not in DELTA_NAMES for v in value):
            raise self.error("vary", f"must be a list of Δs names ({', '.join(DELTA_NAMES)}), got {value!r}")
        return tuple(sorted({DELTA_NAMES.index(v) for v in value}))

    def waypoints(self, value: Any, steps: int) -> tuple[Waypoint, ...]:
        """Waypoints: each `{step, position, frame}` or `{arc: {hinge, axis, radius, angles_deg, steps}}`."""
        if not isinstance(value, list):
            raise self.error("waypoints", f"must be a list, got {value!r}")
        out: list[Waypoint] = []
        for i, entry in enumerate(value):
            where = f"waypoints[{i}]"
            if isinstance(entry, Mapping) and "arc" in entry:
                self.mapping(entry, where, ("arc",))
                a = self.mapping(entry["arc"], f"{where}.arc", ("hinge", "axis", "radius", "angles_deg", "steps"),
                                 ("hinge", "axis", "radius", "angles_deg", "steps"))
                if a["axis"] not in ("x", "y", "z"):
                    raise self.error(f"{where}.arc.axis", f"must be x, y or z, got {a['axis']!r}")
                angles, arc_steps = a["angles_deg"], a["steps"]
                if not isinstance(angles, list) or not isinstance(arc_steps, list) or len(angles) != len(arc_steps) \
                        or not angles:
                    raise self.error(f"{where}.arc", "angles_deg and steps must be lists of the same, non-zero length")
                out += arc(self.vector(a["hinge"], f"{where}.arc.hinge", 3), a["axis"],
                           self.vector(a["radius"], f"{where}.arc.radius", 3),
                           tuple(self.number(v, f"{where}.arc.angles_deg[{k}]") for k, v in enumerate(angles)),
                           tuple(self.integer(v, f"{where}.arc.steps[{k}]") for k, v in enumerate(arc_steps)))
            else:
                w = self.mapping(entry, where, ("step", "position", "frame"), ("step", "position"))
                frame = w.get("frame", "object")
                if frame not in ("object", "world"):
                    raise self.error(f"{where}.frame", f"must be object or world, got {frame!r}")
                out.append(Waypoint(self.integer(w["step"], f"{where}.step"),
                                    self.vector(w["position"], f"{where}.position", 3), frame))  # type: ignore[arg-type]
        last = 0
        for i, w in enumerate(out):
            if not last < w.step <= steps:
                raise self.error("waypoints", f"waypoint {i} is at step {w.step}: steps must increase, within 1..{steps}")
            last = w.step
        return tuple(out)


def parse_task(doc: Any, path: Path, scene_dir: Path | None) -> Task:
    """The Task of a parsed task file (`scene_dir`: where its scene is; None for ASSETS_DIR)."""
    f = _Fields(path)
    if not isinstance(doc, Mapping):
        raise TaskFileError(f"{path}: a task file must be a YAML mapping of fields, got {type(doc).__name__}")
    for key in doc:
        if key not in _REQUIRED + _OPTIONAL:
            raise f.error(str(key), f"unknown field (known: {', '.join(_REQUIRED + _OPTIONAL)})")
    for key in _REQUIRED:
        if key not in doc:
            raise f.error(key, "missing")
    name = f.text(doc["name"], "name")
    if not _NAME_RE.match(name):
        raise f.error("name", f"must be lower case letters, digits and _ (it names bags and ROS requests), got {name!r}")
    unit = doc["unit"]
    if unit not in ("deg", "m"):
        raise f.error("unit", f"must be deg (a hinge) or m (a slide), got {unit!r}")
    kitchen = None
    if isinstance(doc["scene"], Mapping):
        f.mapping(doc["scene"], "scene", ("franka_kitchen",), ("franka_kitchen",))
        kitchen = f.kitchen(doc["scene"]["franka_kitchen"])
        scene = "kitchen_env_model.xml"
    else:
        scene = f.text(doc["scene"], "scene")
        if not ((ASSETS_DIR if scene_dir is None else scene_dir) / scene).is_file():
            raise f.error("scene", f"no MJCF file {scene!r} next to the task file")
    steps = f.integer(doc["steps"], "steps")
    bounds = f.mapping(doc["bounds"], "bounds", ("low", "high"), ("low", "high"))
    low, high = f.delta(bounds["low"], "bounds.low"), f.delta(bounds["high"], "bounds.high")
    for i, (lo, hi) in enumerate(zip(low, high)):
        if lo > hi:
            raise f.error(f"bounds.{DELTA_NAMES[i]}", f"low {lo:.4g} is above high {hi:.4g}")
    waypoints = f.waypoints(doc["waypoints"], steps) if "waypoints" in doc else ()
    grasp = f.grasp(doc["grasp"], steps) if "grasp" in doc else None
    source_bag = None
    if "source_bag" in doc:
        source_bag = (path.parent / f.text(doc["source_bag"], "source_bag")).resolve()
    if not waypoints and grasp is None and source_bag is None:
        raise f.error("waypoints", "missing: a task needs demonstration waypoints, a grasp or a source_bag")
    robot = f.robot(doc.get("robot", PANDA_ARM.name), doc.get("home"))
    benchmark = None
    if "benchmark" in doc:
        benchmark = f.text(doc["benchmark"], "benchmark")
        if kitchen is None:
            raise f.error("benchmark", "a benchmark check needs a franka_kitchen scene")
    camera = Camera()
    if "camera" in doc:
        c = f.mapping(doc["camera"], "camera", ("lookat", "distance", "azimuth", "elevation"))
        camera = Camera(lookat=f.vector(c.get("lookat", camera.lookat), "camera.lookat", 3),  # type: ignore[arg-type]
                        distance=f.positive(c.get("distance", camera.distance), "camera.distance"),
                        azimuth=f.number(c.get("azimuth", camera.azimuth), "camera.azimuth"),
                        elevation=f.number(c.get("elevation", camera.elevation), "camera.elevation"))
    task = Task(
        name=name, scene=scene, object_joint=f.text(doc["object_joint"], "object_joint"), unit=unit,
        initial=f.number(doc["initial"], "initial"), goal=f.number(doc["goal"], "goal"),
        success_threshold=f.positive(doc["success_threshold"], "success_threshold"),
        bounds_low=low, bounds_high=high, hard_target=f.delta(doc["hard_target"], "hard_target"), steps=steps,
        learning_rate=f.positive(doc.get("learning_rate", 0.02), "learning_rate"), waypoints=waypoints,
        description=str(doc.get("description", "")).strip(), camera=camera, robot=robot,
        base_body=f.text(doc.get("base_body", "object_base"), "base_body"),
        substeps=f.integer(doc.get("substeps", 1), "substeps"), kitchen=kitchen, benchmark=benchmark, grasp=grasp,
        vary=f.vary(doc["vary"]) if "vary" in doc else (0, 1, 5),
        budget=f.integer(doc["budget"], "budget") if "budget" in doc else 0, scene_dir=scene_dir, source_bag_path=source_bag,
        task_file=path, ros=f.ros(doc["ros"], len(robot.joints)) if "ros" in doc else RosFrame())
    try:
        validate_delta(task, task.hard_target)
    except ValueError as exc:
        raise f.error("hard_target", str(exc)) from None
    return task


def read_yaml(path: Path) -> Any:
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FileNotFoundError(f"no task file {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise TaskFileError(f"{path}: cannot read the task file: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise TaskFileError(f"{path}: not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None


def _check_scene(task: Task, path: Path) -> None:
    """The scene compiles, has the robot's joints, a movable base body and the object joint, of the task's unit."""
    import mujoco

    from ros_difftransfer.scene import base_body_problem, load_model

    try:
        m = load_model(task)
    except Exception as exc:  # MuJoCo's compiler raises ValueError with its own message
        raise TaskFileError(f"{path}: field 'scene': {task.scene} does not compile: {str(exc).splitlines()[0]}") from None
    joints = [m.joint(i).name for i in range(m.njnt)]
    if task.object_joint not in joints:
        raise TaskFileError(f"{path}: field 'object_joint': {task.scene} has no joint {task.object_joint!r} "
                            f"(its joints: {', '.join(j for j in joints if j not in task.robot.joints)})")
    kind = m.jnt_type[m.joint(task.object_joint).id]
    want = mujoco.mjtJoint.mjJNT_HINGE if task.unit == "deg" else mujoco.mjtJoint.mjJNT_SLIDE
    if kind != want:
        raise TaskFileError(f"{path}: field 'unit': {task.object_joint} is a {mujoco.mjtJoint(kind).name[6:].lower()} "
                            f"joint, so its unit is {'m' if task.unit == 'deg' else 'deg'}")
    missing = [j for j in task.robot.joints if j not in joints]
    if missing:
        raise TaskFileError(f"{path}: field 'scene': {task.scene} lacks the robot's joints {', '.join(missing)}")
    if m.nu != len(task.robot.joints):
        raise TaskFileError(f"{path}: field 'robot': {task.scene} has {m.nu} actuators, the robot "
                            f"{task.robot.name} {len(task.robot.joints)} joints")
    problem = base_body_problem(m, task.base_body)
    if problem:
        raise TaskFileError(f"{path}: field 'base_body': {problem}")


def load_task_file(path: str | Path) -> Task:
    """The task a YAML file defines (its scene and source bag relative to the file), checked
    against its MJCF; TaskFileError naming the field otherwise. Does not register it."""
    path = Path(path).expanduser().resolve()
    task = parse_task(read_yaml(path), path, path.parent)
    _check_scene(task, path)
    return task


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
