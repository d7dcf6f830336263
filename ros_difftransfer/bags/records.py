"""What the project's bags hold: the record types, their topics and their ROS message types.

The library core depends on this module alone (plain dataclasses over numpy, no rosbags): a
record is one message of a bag, validated when it is made, compared field by field (arrays by
value). :mod:`.cdr` turns records into CDR bytes and back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, TypeVar

import numpy as np

TOPIC_SOURCE_ACTIONS = "/difftransfer/source_actions"
TOPIC_ACTIONS = "/difftransfer/actions"
TOPIC_PATH = "/difftransfer/path"
TOPIC_PROGRESS = "/difftransfer/progress"
TOPIC_SUMMARY = "/difftransfer/summary"
TOPIC_JOINT_STATES = "/joint_states"
TOPIC_SCENE_MARKERS = "/difftransfer/scene_markers"
TOPIC_TF = "/tf"
TOPIC_JOINT_TRAJECTORY = "/difftransfer/joint_trajectory"

TYPE_ACTION_SEQUENCE = "difftransfer_interfaces/msg/ActionSequence"
TYPE_PATH_HOP = "difftransfer_interfaces/msg/PathHop"
TYPE_TRANSFER_PATH = "difftransfer_interfaces/msg/TransferPath"
TYPE_TRANSFER_SUMMARY = "difftransfer_interfaces/msg/TransferSummary"
TYPE_JOINT_STATE = "sensor_msgs/msg/JointState"
TYPE_MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
TYPE_TF_MESSAGE = "tf2_msgs/msg/TFMessage"
TYPE_JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"

#: visualization_msgs/Marker's shape types that scene geoms become.
MARKER_CUBE, MARKER_SPHERE, MARKER_CYLINDER = 1, 2, 3


def as_f64(value: Any, name: str, shape: tuple[int | None, ...] | None = None) -> np.ndarray:
    """``value`` as a float64 array (copied), checking its shape; ``None`` in shape is free."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric, got {value!r}") from exc
    if shape is not None:
        ok = arr.ndim == len(shape) and all(s is None or s == a for s, a in zip(shape, arr.shape, strict=True))
        if not ok:
            want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
            raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    return arr


def _point(value: Any, name: str) -> np.ndarray:
    """A task point: Δs (6 values), then a shape task's k shape values."""
    arr = as_f64(value, name, (None,))
    if arr.size < 6:
        raise ValueError(f"{name} must have 6 values (Δs), then any shape values, got {arr.size}")
    return arr


class _ArrayEq:
    """Field-wise equality that compares numpy arrays by value (dataclass eq cannot), a NaN
    equal to a NaN (a record's "not measured")."""

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        for f in fields(self):  # type: ignore[arg-type]
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                if not np.array_equal(np.asarray(a), np.asarray(b)):
                    return False
            elif a != b and not (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)):
                return False
        return True

    __hash__ = None  # type: ignore[assignment]


@dataclass(eq=False)
class ActionRecord(_ArrayEq):
    """An action sequence for one task and object pose change (ActionSequence.msg).

    ``actuator_targets`` is (T, m) with one column per entry of ``joint_names``;
    in the message it is flattened row-major (step, joint) and ``steps`` = T.
    """

    task: str
    scene_file: str
    scene_sha256: str
    delta: np.ndarray
    control_dt: float
    joint_names: list[str]
    actuator_targets: np.ndarray
    initial_qpos: np.ndarray
    initial_qvel: np.ndarray

    def __post_init__(self) -> None:
        self.task, self.scene_file, self.scene_sha256 = (str(self.task), str(self.scene_file), str(self.scene_sha256))
        self.joint_names = [str(n) for n in self.joint_names]
        m = len(self.joint_names)
        self.delta = _point(self.delta, "ActionRecord.delta")
        self.control_dt = float(self.control_dt)
        if not (math.isfinite(self.control_dt) and self.control_dt > 0):
            raise ValueError(f"ActionRecord.control_dt must be > 0 seconds, got {self.control_dt}")
        self.actuator_targets = as_f64(
            self.actuator_targets, f"ActionRecord.actuator_targets (T, m={m} joints)", (None, m)
        )
        self.initial_qpos = as_f64(self.initial_qpos, "ActionRecord.initial_qpos", (m,))
        self.initial_qvel = as_f64(self.initial_qvel, "ActionRecord.initial_qvel", (m,))

    @property
    def steps(self) -> int:
        """T, the number of control steps."""
        return int(self.actuator_targets.shape[0])


@dataclass(eq=False)
class HopRecord(_ArrayEq):
    """One transferStep attempt of the path search (PathHop.msg)."""

    hop_index: int
    delta: np.ndarray
    iterations: int
    loss: float
    distance: float
    accepted: bool
    q_value: float

    def __post_init__(self) -> None:
        self.hop_index = int(self.hop_index)
        self.delta = _point(self.delta, "HopRecord.delta")
        self.iterations = int(self.iterations)
        self.loss, self.distance, self.q_value = (float(self.loss), float(self.distance), float(self.q_value))
        self.accepted = bool(self.accepted)


@dataclass(eq=False)
class SummaryRecord(_ArrayEq):
    """The outcome of one transfer run (TransferSummary.msg without its header).

    ``distance`` is d of the C-engine replay of the final actions, ``distance_mjx`` the
    optimiser's own (MJX) d of them; ``reason`` says why the run ended. The cost account
    (``forward_steps`` ... ``sim_s``, see ``result.Cost``) says what the run simulated;
    ``iterations_offline`` is N spent before the run and shared by many (MAML's meta-training);
    ``resumed`` the attempts carried over from a checkpoint (a run that went on after a peer died);
    ``limit_names`` and ``limit_ratios`` how near the robot's limits the final actions are.
    """

    task: str
    method: str
    seed: int
    delta_target: np.ndarray
    success: bool
    iterations: int
    subtasks: int
    rejected: int
    rollouts: int
    distance: float
    distance_mjx: float
    distance_unit: str
    wall_s: float
    reason: str
    params_yaml: str
    forward_steps: int = 0
    backward_steps: int = 0
    gradient_evals: int = 0
    batched_calls: int = 0
    sim_s: float = 0.0
    iterations_offline: int = 0
    resumed: int = 0
    benchmark: str = ""  # the benchmark's element that also judged the run ("" when the task has no such judge)
    benchmark_success: bool = False
    benchmark_distance: float = math.nan
    #: The robot's limits the final actions are measured against, and the largest ratio to each
    #: (`engine.controller.limit_report`); empty in a summary recorded before they were.
    limit_names: list[str] = field(default_factory=list)
    limit_ratios: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        self.limit_names = [str(n) for n in self.limit_names]
        self.limit_ratios = as_f64(self.limit_ratios, "SummaryRecord.limit_ratios", (len(self.limit_names),))
        self.resumed = int(self.resumed)
        self.benchmark, self.benchmark_success = str(self.benchmark), bool(self.benchmark_success)
        self.benchmark_distance = float(self.benchmark_distance)
        self.forward_steps, self.backward_steps = int(self.forward_steps), int(self.backward_steps)
        self.gradient_evals, self.batched_calls = int(self.gradient_evals), int(self.batched_calls)
        self.sim_s, self.iterations_offline = float(self.sim_s), int(self.iterations_offline)
        self.task, self.method = str(self.task), str(self.method)
        self.seed = int(self.seed)
        self.delta_target = as_f64(self.delta_target, "SummaryRecord.delta_target", (None,))
        self.success = bool(self.success)
        self.iterations, self.subtasks = int(self.iterations), int(self.subtasks)
        self.rejected, self.rollouts = int(self.rejected), int(self.rollouts)
        self.distance, self.distance_mjx = float(self.distance), float(self.distance_mjx)
        self.wall_s = float(self.wall_s)
        self.distance_unit, self.reason = str(self.distance_unit), str(self.reason)
        self.params_yaml = str(self.params_yaml)


@dataclass(eq=False)
class JointStateFrame(_ArrayEq):
    """One sensor_msgs/JointState sample, ``t`` seconds after the bag's start.

    ``position`` and ``velocity`` are each either empty or one value per name,
    as in ROS.
    """

    t: float
    names: list[str]
    position: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        self.t = float(self.t)
        if not (math.isfinite(self.t) and self.t >= 0):
            raise ValueError(f"JointStateFrame.t must be >= 0 seconds from start, got {self.t}")
        self.names = [str(n) for n in self.names]
        n = len(self.names)
        for attr in ("position", "velocity"):
            arr = as_f64(getattr(self, attr), f"JointStateFrame.{attr}", (None,))
            if arr.size not in (0, n):
                raise ValueError(
                    f"JointStateFrame.{attr} has {arr.size} values for {n} names (must be empty or one per name)"
                )
            setattr(self, attr, arr)


@dataclass(eq=False)
class TrajectoryRecord(_ArrayEq):
    """Actions as a controller takes them (trajectory_msgs/JointTrajectory): the robot's joint
    names, one point per control step with its positions (the actuators' targets), velocities
    and accelerations (each empty, or one row per point) and ``times`` (time_from_start,
    seconds). The header's stamp is zero: start on receipt."""

    joint_names: list[str]
    positions: np.ndarray
    times: np.ndarray
    velocities: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    accelerations: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def __post_init__(self) -> None:
        self.joint_names = [str(n) for n in self.joint_names]
        m = len(self.joint_names)
        if len(set(self.joint_names)) != m:
            raise ValueError(f"TrajectoryRecord.joint_names must be distinct, got {self.joint_names}")
        self.positions = as_f64(self.positions, f"TrajectoryRecord.positions (T, m={m} joints)", (None, m))
        self.times = as_f64(self.times, f"TrajectoryRecord.times (T={len(self.positions)})", (len(self.positions),))
        for name in ("velocities", "accelerations"):
            value = np.asarray(getattr(self, name), float)
            rows = (len(self.positions), m) if value.size else (0, m)
            setattr(self, name, as_f64(value.reshape(rows), f"TrajectoryRecord.{name} (empty or T x m)", rows))
        if len(self.times) and (self.times[0] <= 0 or np.any(np.diff(self.times) <= 0)):
            raise ValueError("TrajectoryRecord.times must increase from above 0 (time_from_start of each point)")

    @classmethod
    def of_actions(
        cls,
        actions: ActionRecord,
        joint_names: list[str] | None = None,
        velocities: np.ndarray | None = None,
        accelerations: np.ndarray | None = None,
    ) -> TrajectoryRecord:
        """The trajectory of an action sequence: step k's targets at (k + 1) control steps,
        under the robot's `joint_names` (default: the model's, ``actions.joint_names``), with the
        velocities and accelerations of the motion they stand for where given
        (:func:`ros_difftransfer.tasks.limits.joint_trajectory` gives them)."""
        names = list(actions.joint_names if not joint_names else joint_names)
        if len(names) != len(actions.joint_names):
            raise ValueError(
                f"{len(names)} joint names for {len(actions.joint_names)} actuated joints "
                f"({', '.join(actions.joint_names)}): give one robot name per joint, in their order"
            )
        empty = np.zeros((0, len(names)))
        return cls(
            names,
            actions.actuator_targets,
            actions.control_dt * np.arange(1, actions.steps + 1),
            empty if velocities is None else velocities,
            empty if accelerations is None else accelerations,
        )


@dataclass(eq=False)
class SceneShape(_ArrayEq):
    """One drawable part of the scene (a geom, or a capsule's cap) as a visualization_msgs/Marker,
    fixed in the frame of the body that carries it, so TF moves it.

    ``shape`` is a Marker type (MARKER_CUBE, MARKER_SPHERE, MARKER_CYLINDER); ``position`` and
    ``orientation`` (x, y, z, w) are its pose in ``frame_id``; ``scale`` its size in metres (a
    cube's sides, a sphere's or cylinder's diameters and a cylinder's length); ``color`` RGBA."""

    frame_id: str
    ns: str
    id: int
    shape: int
    position: np.ndarray
    orientation: np.ndarray
    scale: np.ndarray
    color: np.ndarray

    def __post_init__(self) -> None:
        self.frame_id, self.ns, self.id, self.shape = str(self.frame_id), str(self.ns), int(self.id), int(self.shape)
        if self.shape not in (MARKER_CUBE, MARKER_SPHERE, MARKER_CYLINDER):
            raise ValueError(f"SceneShape.shape must be a Marker CUBE, SPHERE or CYLINDER, got {self.shape}")
        self.position = as_f64(self.position, "SceneShape.position", (3,))
        self.orientation = as_f64(self.orientation, "SceneShape.orientation (x, y, z, w)", (4,))
        self.scale = as_f64(self.scale, "SceneShape.scale", (3,))
        self.color = as_f64(self.color, "SceneShape.color (r, g, b, a)", (4,))


@dataclass(eq=False)
class SceneFrame(_ArrayEq):
    """The scene's TF tree at one instant, ``t`` seconds after the bag's start: one transform per
    body, from ``parents[i]`` to ``children[i]`` (translation in metres, rotation x, y, z, w)."""

    t: float
    parents: list[str]
    children: list[str]
    translations: np.ndarray
    rotations: np.ndarray

    def __post_init__(self) -> None:
        self.t = float(self.t)
        if not (math.isfinite(self.t) and self.t >= 0):
            raise ValueError(f"SceneFrame.t must be >= 0 seconds from start, got {self.t}")
        self.parents, self.children = [str(p) for p in self.parents], [str(c) for c in self.children]
        n = len(self.children)
        if len(self.parents) != n:
            raise ValueError(f"SceneFrame has {len(self.parents)} parents for {n} children")
        self.translations = as_f64(self.translations, "SceneFrame.translations", (n, 3))
        self.rotations = as_f64(self.rotations, "SceneFrame.rotations (x, y, z, w)", (n, 4))


Record = ActionRecord | HopRecord | SummaryRecord | JointStateFrame | TrajectoryRecord


def message_fields(record: ActionRecord | HopRecord | SummaryRecord) -> dict[str, Any]:
    """The fields of an action, hop or summary record by name, which are its message's fields (no
    header); an action record's (T, m) targets flattened row-major beside ``steps`` = T, as
    ActionSequence.msg holds them.

    A subclass's extra fields (path_search's hop depth) are left out: they are not in the message."""
    cls = next(c for c in (ActionRecord, HopRecord, SummaryRecord) if isinstance(record, c))
    out = {f.name: getattr(record, f.name) for f in fields(cls)}
    if isinstance(record, ActionRecord):
        out.update(steps=record.steps, actuator_targets=np.ascontiguousarray(record.actuator_targets).reshape(-1))
    return out


FieldRecord = TypeVar("FieldRecord", ActionRecord, HopRecord, SummaryRecord)


def record_from_fields(cls: type[FieldRecord], msg: Any) -> FieldRecord:
    """An action, hop or summary record from a message object with its fields (rosbags' or rclpy's);
    a field the message lacks (a summary recorded before the benchmark fields) keeps its default.
    An action message's flat targets become (steps, joints); ValueError when they are not that many."""
    values = {f.name: getattr(msg, f.name) for f in fields(cls) if hasattr(msg, f.name)}
    if cls is ActionRecord:
        m, steps = len(msg.joint_names), int(msg.steps)
        flat = np.asarray(msg.actuator_targets, dtype=np.float64)
        if flat.size != steps * m:
            raise ValueError(
                f"actuator_targets holds {flat.size} values but steps*joints = {msg.steps}*{m} = {steps * m}"
            )
        values["actuator_targets"] = flat.reshape(steps, m)
    return cls(**values)
