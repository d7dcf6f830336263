"""Conversions between the project's ROS messages and numpy / library objects.

``float64[]`` fields are filled with ``array.array('d', x.tobytes())`` (the fastest way rclpy
accepts) and read back with ``np.frombuffer`` (no copy). Readers validate what a peer sent and
raise ValueError with a message meant for the response's ``message`` field: it starts with the
field's name, and a value it echoes is cut short (:func:`short`), so that a 100 kB bad name is
not sent back whole.
"""

from __future__ import annotations

import array
import importlib
import math
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from difftransfer_interfaces.msg import ActionSequence, PathHop, TransferPath, TransferSummary

from ros_difftransfer.bags import ActionRecord, BagError, HopRecord, SummaryRecord
from ros_difftransfer.bags.records import message_fields, record_from_fields
from ros_difftransfer.engine.demos import action_record, load_source
from ros_difftransfer.engine.scene import scene_facts
from ros_difftransfer.tasks import TASK_NAMES, Task, get_task, validate_delta
from ros_difftransfer.tasks.pose import POSE_FIELDS, task_delta_of_pose

# Status codes, identical in every response of the interface package (checked in the tests).
STATUS_OK = 0
STATUS_FAILED = 1
STATUS_INVALID = 2
STATUS_BUSY = 3
STATUS_CANCELED = 4
STATUS_NAMES = {
    STATUS_OK: "OK",
    STATUS_FAILED: "FAILED",
    STATUS_INVALID: "INVALID",
    STATUS_BUSY: "BUSY",
    STATUS_CANCELED: "CANCELED",
}

#: Longest echo of a request's value in a message (:func:`short`).
ECHO_LIMIT = 200


def short(value: Any, limit: int = ECHO_LIMIT) -> str:
    """``repr(value)`` cut to ``limit`` characters (saying how long it was): what a refusal echoes."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def f64(x: Any) -> array.array:
    """A ``float64[]`` field value from anything array-like (C-contiguous float64 bytes)."""
    return array.array("d", np.ascontiguousarray(np.asarray(x, dtype=np.float64)).reshape(-1).tobytes())


def from_f64(field: Any) -> np.ndarray:
    """A ``float64[]`` field as a float64 numpy array (a view when the field is a buffer)."""
    if isinstance(field, array.array) and field.typecode == "d":
        return np.frombuffer(field, dtype=np.float64) if len(field) else np.zeros(0)
    return np.asarray(field, dtype=np.float64).reshape(-1)


def interface_class(type_name: str) -> Any:
    """The Python class of a ROS 2 interface type ``pkg/msg/Name`` (or ``srv``, ``action``).

    ValueError when the name is not of that form, ImportError naming the type when its Python
    class is not installed in this environment."""
    parts = type_name.split("/")
    if len(parts) != 3 or parts[1] not in ("msg", "srv", "action") or not all(parts):
        raise ValueError(f"{type_name!r} is not a ROS 2 interface type 'pkg/msg/Name'")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])
    except (ImportError, AttributeError) as exc:
        raise ImportError(f"the Python class of {type_name} is not installed in this environment ({exc})") from None


def stamp_msg(t_ns: int | None = None) -> Any:
    """A builtin_interfaces/Time for ``t_ns`` (default: the wall clock now)."""

    t_ns = time.time_ns() if t_ns is None else int(t_ns)
    sec, nsec = divmod(t_ns, 1_000_000_000)
    return Time(sec=int(sec), nanosec=int(nsec))


# --------------------------------------------------------------------------- action sequences


def record_to_msg(record: ActionRecord, stamp: Any = None) -> Any:
    """An ActionSequence message holding ``record`` (actuator targets flattened row-major)."""

    msg = ActionSequence()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.task = record.task
    msg.scene_file = record.scene_file
    msg.scene_sha256 = record.scene_sha256
    msg.delta = f64(record.delta)
    msg.control_dt = float(record.control_dt)
    msg.joint_names = list(record.joint_names)
    msg.steps = int(record.steps)
    msg.actuator_targets = f64(record.actuator_targets)
    msg.initial_qpos = f64(record.initial_qpos)
    msg.initial_qvel = f64(record.initial_qvel)
    return msg


def actions_msg(task: Task | str, actions: np.ndarray, delta: np.ndarray, stamp: Any = None) -> Any:
    """The ActionSequence of ``actions`` (T, m) solving ``task`` at Δs ``delta``."""

    task = get_task(task) if isinstance(task, str) else task
    return record_to_msg(action_record(task, np.asarray(actions, float), np.asarray(delta, float)), stamp)


def msg_to_record(msg: Any) -> ActionRecord:
    """The ActionRecord of an ActionSequence message; ValueError when it is malformed."""
    m = len(msg.joint_names)
    values = from_f64(msg.actuator_targets)
    steps = int(msg.steps)
    if m == 0 or steps == 0 or values.size != steps * m:
        raise ValueError(
            f"ActionSequence has steps={steps}, {m} joint names and {values.size} actuator "
            f"targets; expected steps x joints = {steps * m} values"
        )
    return ActionRecord(
        task=msg.task,
        scene_file=msg.scene_file,
        scene_sha256=msg.scene_sha256,
        delta=from_f64(msg.delta),
        control_dt=msg.control_dt,
        joint_names=list(msg.joint_names),
        actuator_targets=values.reshape(steps, m),
        initial_qpos=from_f64(msg.initial_qpos),
        initial_qvel=from_f64(msg.initial_qvel),
    )


def check_task(name: str, field: str = "task") -> Task:
    """The task called ``name``; ValueError naming ``field`` and listing the known ones otherwise."""
    if not name:
        raise ValueError(f"{field}: no task given: set it to one of {', '.join(TASK_NAMES)}")
    if name not in TASK_NAMES:
        raise ValueError(f"{field}: unknown task {short(name)}: choose one of {', '.join(TASK_NAMES)}")
    return get_task(name)


def check_delta(task: Task, values: Any, field: str) -> np.ndarray:
    """A Δs field (6 values inside the task's bounds) as an array; ValueError naming ``field``."""
    try:
        return validate_delta(task, from_f64(values))
    except ValueError as exc:
        raise ValueError(f"{field}: {exc}") from None


def check_target(
    task: Task, delta_target: Any, target_pose: Any, field: str = "delta_target", pose_field: str = "target_pose"
) -> np.ndarray:
    """The Δs a request asks for: its ``delta_target``, or, left empty, its ``target_pose`` (a
    geometry_msgs/PoseStamped, given when its header.frame_id is set) turned into Δs through the
    task's frame and source pose (pose.task_delta_of_pose); ValueError naming the field."""

    if not target_pose.header.frame_id:
        return check_delta(task, delta_target, field)
    if len(delta_target):
        raise ValueError(
            f"{field} and {pose_field}: give one target, not both ({pose_field} is set by its header.frame_id)"
        )
    p, q = target_pose.pose.position, target_pose.pose.orientation
    return task_delta_of_pose(
        task,
        scene_facts(task).base_pose0,
        target_pose.header.frame_id,
        [p.x, p.y, p.z],
        [q.x, q.y, q.z, q.w],
        tuple(f"{pose_field}.{f}" for f in POSE_FIELDS),
    )  # type: ignore[arg-type]


def check_scene(task: Task, msg: Any, what: str) -> None:
    """An ActionSequence's scene_file, scene_sha256 and control_dt against the task's scene.

    Empty strings and a control_dt of 0 mean "not given" (the task's); any other value must be
    the task's, so that actions made for another scene, another version of it or another control
    step are refused rather than simulated as if they fitted."""
    facts = scene_facts(task)
    if msg.scene_file and msg.scene_file != task.scene:
        raise ValueError(
            f"{what}.scene_file: task {task.name} is simulated in {task.scene!r}, "
            f"not {short(msg.scene_file)} (leave it empty or send the task's)"
        )
    if msg.scene_sha256 and msg.scene_sha256 != facts.sha256:
        raise ValueError(
            f"{what}.scene_sha256: {short(msg.scene_sha256)} is not the hash of the {task.scene} this "
            f"node simulates ({facts.sha256}): the actions were made for another version of it"
        )
    dt = float(msg.control_dt)
    if dt != 0.0 and not math.isclose(dt, facts.control_dt, rel_tol=1e-9, abs_tol=0.0):
        raise ValueError(
            f"{what}.control_dt: task {task.name} steps at {facts.control_dt:g} s, the actions say "
            f"{dt!r} s (0: the task's)"
        )


def actions_from_msg(
    msg: Any, *, steps: int | None = None, what: str = "actions"
) -> tuple[Task, np.ndarray, np.ndarray]:
    """(task, actions (T, m), Δs) of an ActionSequence, validated; ValueError naming the field.

    Checks the task, its scene (:func:`check_scene`), Δs (6 values inside the task's bounds), the
    joint names (the robot's, in order, or empty), T (``steps`` when given, else the task's) and
    that every value is finite. The initial robot state must be the home posture at rest (or
    empty): the simulator starts there. ``what`` is the message's field in the request.
    """
    task = check_task(msg.task, f"{what}.task")
    check_scene(task, msg, what)
    delta = check_delta(task, msg.delta, f"{what}.delta")
    m = len(task.robot.joints)
    names = list(msg.joint_names)
    if names and names != task.joint_names:
        raise ValueError(
            f"{what}.joint_names must be the robot's joints in order {task.joint_names}, got {short(names)}"
        )
    values = from_f64(msg.actuator_targets)
    t_expected = task.steps if steps is None else int(steps)
    if values.size == 0:
        raise ValueError(f"{what}.actuator_targets is empty; expected T x m = {t_expected} x {m} values")
    if int(msg.steps) != t_expected or values.size != t_expected * m:
        raise ValueError(
            f"{what}.actuator_targets: task {task.name} needs T x m = {t_expected} x {m} actuator "
            f"targets (steps={t_expected}); got steps={int(msg.steps)} and {values.size} values"
        )
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{what}.actuator_targets must be finite (found NaN or Inf)")
    q0 = from_f64(msg.initial_qpos)
    if q0.size and (q0.size != m or not np.allclose(q0, task.home, atol=1e-9)):
        raise ValueError(
            f"{what}.initial_qpos must be empty or the home posture {task.home.tolist()}; "
            f"the simulator starts every rollout there"
        )
    qd0 = from_f64(msg.initial_qvel)
    if qd0.size and (qd0.size != m or np.any(qd0 != 0)):
        raise ValueError(f"{what}.initial_qvel must be empty or {m} zeros; the simulator starts at rest")
    return task, values.reshape(t_expected, m).copy(), delta


def check_source_bag(task: Task, path: str | None, field: str = "source_bag") -> ActionRecord | None:
    """The source demonstration a request names (None when ``path`` is empty): a readable bag of
    the task's actions on its current scene; ValueError naming ``field`` otherwise (a path the OS
    refuses, such as a name over 255 bytes, a missing path, anything that is not such a bag)."""

    if not path:
        return None
    try:
        exists = Path(path).exists()
    except (OSError, ValueError) as exc:  # ENAMETOOLONG, an embedded NUL, ...
        raise ValueError(
            f"{field}: cannot use the path {short(path)}: {getattr(exc, 'strerror', None) or exc}"
        ) from None
    if not exists:
        raise ValueError(f"{field}: {short(path)} does not exist (on the planner's machine)")
    try:
        return load_source(task, path)
    except (OSError, BagError, ValueError) as exc:
        reason = str(exc).removeprefix(f"{path}: ").replace(path, "the bag")
        raise ValueError(
            f"{field}: {short(path)} is not a source demonstration of task {task.name}: {reason}"
        ) from None


def deltas_from(values: Any, task: Task, count: int, what: str = "deltas") -> np.ndarray:
    """``count`` Δs (count, 6) from a flat float64[] field, each validated against the task."""
    flat = from_f64(values)
    if flat.size != 6 * count:
        raise ValueError(f"{what}: expected {count} x 6 = {6 * count} values, got {flat.size}")
    rows = flat.reshape(count, 6)
    return np.stack([check_delta(task, rows[i], f"{what}[{i}]") for i in range(count)]) if count else np.zeros((0, 6))


# --------------------------------------------------------------------------- hops and summaries


def _fields_msg(msg_cls: Any, record: HopRecord | SummaryRecord) -> Any:
    """A message of ``msg_cls`` holding a record's fields (arrays as ``float64[]``)."""
    return msg_cls(
        **{
            name: f64(value) if isinstance(value, np.ndarray) else value
            for name, value in message_fields(record).items()
        }
    )


def hop_to_msg(hop: HopRecord) -> Any:
    """A PathHop message of a hop (a bags.HopRecord, or its subclass result.HopLog)."""

    return _fields_msg(PathHop, hop)


def hop_from_msg(msg: Any) -> HopRecord:
    """The HopRecord of a PathHop message."""
    return record_from_fields(HopRecord, msg)


def summary_to_msg(summary: SummaryRecord, stamp: Any = None) -> Any:
    """A TransferSummary message of a run's summary record (as its bag holds it)."""

    msg = _fields_msg(TransferSummary, summary)
    if stamp is not None:
        msg.header.stamp = stamp
    return msg


def summary_from_msg(msg: Any) -> SummaryRecord:
    """The SummaryRecord of a TransferSummary message."""
    return record_from_fields(SummaryRecord, msg)


def path_msg(task: str, method: str, delta_target: Sequence[float], hops: Iterable[Any], stamp: Any = None) -> Any:
    """A TransferPath message: every attempt of one run, in order."""

    msg = TransferPath(task=task, method=method, delta_target=f64(delta_target), hops=[hop_to_msg(h) for h in hops])
    if stamp is not None:
        msg.header.stamp = stamp
    return msg
