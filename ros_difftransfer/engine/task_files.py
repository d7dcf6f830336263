"""A user's task file, loaded, checked against its scene and registered (`--task-file`, `task_files`).

The task layer parses the file (:mod:`ros_difftransfer.tasks.task_file`); whether its scene
compiles and fits the task (the robot's joints and actuators, the object joint and its unit, a
movable base body) needs the C engine, so it is checked here, before the task is registered.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import mujoco

from ros_difftransfer.engine.scene import base_body_problem, load_model
from ros_difftransfer.engine.shape import shape_map, shape_problem
from ros_difftransfer.tasks import Task, TaskFileError, parse_task, read_yaml, register


def check_scene(task: Task, path: Path) -> None:
    """The scene compiles, has the robot's joints, a movable base body and the object joint, of
    the task's unit; its shape effects name geoms and bodies it has, and the shapes at their
    bounds compile (their inertia in the source's principal frames)."""
    try:
        m = load_model(task)
    except Exception as exc:  # MuJoCo's compiler raises ValueError with its own message
        raise TaskFileError(
            f"{path}: field 'scene': {task.scene} does not compile: {str(exc).splitlines()[0]}"
        ) from None
    joints = [m.joint(i).name for i in range(m.njnt)]
    if task.object_joint not in joints:
        raise TaskFileError(
            f"{path}: field 'object_joint': {task.scene} has no joint {task.object_joint!r} "
            f"(its joints: {', '.join(j for j in joints if j not in task.robot.joints)})"
        )
    kind = m.jnt_type[m.joint(task.object_joint).id]
    want = mujoco.mjtJoint.mjJNT_HINGE if task.unit == "deg" else mujoco.mjtJoint.mjJNT_SLIDE
    if kind != want:
        raise TaskFileError(
            f"{path}: field 'unit': {task.object_joint} is a {mujoco.mjtJoint(kind).name[6:].lower()} "
            f"joint, so its unit is {'m' if task.unit == 'deg' else 'deg'}"
        )
    missing = [j for j in task.robot.joints if j not in joints]
    if missing:
        raise TaskFileError(f"{path}: field 'scene': {task.scene} lacks the robot's joints {', '.join(missing)}")
    if m.nu != len(task.robot.joints):
        raise TaskFileError(
            f"{path}: field 'robot': {task.scene} has {m.nu} actuators, the robot "
            f"{task.robot.name} {len(task.robot.joints)} joints"
        )
    problem = base_body_problem(m, task.base_body)
    if problem:
        raise TaskFileError(f"{path}: field 'base_body': {problem}")
    problem = shape_problem(task, m)
    if problem:
        raise TaskFileError(f"{path}: field '{problem.split(':')[0]}': {problem.partition(': ')[2]}")
    if task.shape:
        try:
            shape_map(task)
        except ValueError as exc:
            raise TaskFileError(f"{path}: field 'shape': {exc}") from None


def load_task_file(path: str | Path) -> Task:
    """The task a YAML file defines (its scene and source bag relative to the file), checked
    against its MJCF; TaskFileError naming the field otherwise. Does not register it."""
    path = Path(path).expanduser().resolve()
    task = parse_task(read_yaml(path), path, path.parent)
    check_scene(task, path)
    return task


def register_task_file(path: str | Path) -> Task:
    """Load a task file and register its task (`tasks.register`: the same task again is a no-op,
    a different one under a registered name is refused)."""
    return register(load_task_file(path))


def register_task_files(paths: Iterable[str | Path]) -> list[Task]:
    """:func:`register_task_file` of each path, in order."""
    return [register_task_file(p) for p in paths]
