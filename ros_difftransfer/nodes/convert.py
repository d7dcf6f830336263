"""Conversions between the project's ROS messages and numpy / library objects.

``float64[]`` fields are filled with ``array.array('d', x.tobytes())`` (the fastest way rclpy
accepts) and read back with ``np.frombuffer`` (no copy). Readers validate what a peer sent and
raise ValueError with a message meant for the response's ``message`` field: it starts with the
field's name, and a value it echoes is cut short (:func:`short`), so that a 100 kB bad name is
not sent back whole.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ros_difftransfer.bags import ActionRecord, BagError
from ros_difftransfer.engine.demos import action_record, load_source
from ros_difftransfer.engine.scene import scene_facts
from ros_difftransfer.nodes.messages import from_f64, record_to_msg
from ros_difftransfer.tasks import TASK_NAMES, ShapeError, Task, get_task, shape_point, validate_delta
from ros_difftransfer.tasks.pose import POSE_FIELDS, task_delta_of_pose
from ros_difftransfer.tasks.types import short

# --------------------------------------------------------------------------- action sequences


def actions_msg(task: Task | str, actions: np.ndarray, delta: np.ndarray, stamp: Any = None) -> Any:
    """The ActionSequence of ``actions`` (T, m) solving ``task`` at Δs ``delta``."""

    task = get_task(task) if isinstance(task, str) else task
    return record_to_msg(action_record(task, np.asarray(actions, float), np.asarray(delta, float)), stamp)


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


def check_shape(
    task: Task,
    names: Any,
    values: Any,
    names_field: str = "shape_names",
    values_field: str = "shape_values",
    offset: int = 0,
) -> np.ndarray:
    """A request's target shape σ from its parallel name and value fields (``shape_point``: the
    task's parameters in order, 0 where not named; both empty: the source shape); ValueError
    naming the field (``values_field[offset + i]``: where the values are one row of a longer
    field)."""
    try:
        return shape_point(task, [str(n) for n in names], from_f64(values))
    except ShapeError as exc:
        if exc.where == "task":
            where, tail = names_field, f"; leave it and {values_field} empty"
        elif exc.where == "count":
            where, tail = values_field, f" of {names_field}"
        elif exc.where == "name":
            where, tail = f"{names_field}[{exc.index}]", ""
        else:
            where, tail = f"{values_field}[{offset + (exc.index or 0)}]", ""
        raise ValueError(f"{where}: {exc}{tail}") from None


def with_shape(task: Task, delta: np.ndarray, sigma: np.ndarray, field: str = "delta_target") -> np.ndarray:
    """The task point of a request's Δs (or a whole task point) and its shape fields' σ; a
    whole task point in ``field`` and a shape in the shape fields too is refused naming both."""
    if not task.shape:
        return delta
    if np.any(sigma) and np.any(delta[6:]):
        raise ValueError(f"{field} and shape_names: give the shape one way, not both")
    return delta if not np.any(sigma) else np.concatenate([delta[:6], sigma])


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
    """``count`` task points (count, 6 + k) from a flat float64[] field, each validated against
    the task: Δs, then a shape task's σ (k = 0 for a pose task)."""
    flat = from_f64(values)
    n = task.dim
    if flat.size != n * count:
        raise ValueError(f"{what}: expected {count} x {n} = {n * count} values, got {flat.size}")
    rows = flat.reshape(count, n)
    return np.stack([check_delta(task, rows[i], f"{what}[{i}]") for i in range(count)]) if count else np.zeros((0, n))


# --------------------------------------------------------------------------- hops and summaries
