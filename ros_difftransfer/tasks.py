"""The task registry: the paper's four articulated-object tasks, the Franka Kitchen ones, and a user's own.

The built-in tasks are the YAML files `assets/<name>.yaml`, loaded here at import; a user's own is
loaded with :func:`register_task_file` (the CLI's `--task-file`, the nodes' `task_files`
parameter). What a task is and how its file is read: :mod:`ros_difftransfer.task_spec`, whose
names are also importable from here.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from ros_difftransfer.task_spec import (  # noqa: F401  (re-exported: the package imports tasks' names from here)
    ASSETS_DIR,
    BAGS_DIR,
    BUILTIN_TASKS,
    DEG,
    DELTA_NAMES,
    FRANKA_KITCHEN,
    KITCHEN_TASKS,
    PANDA_ARM,
    PAPER_TASKS,
    ROBOT_HOME,
    ROBOT_JOINTS,
    Camera,
    Grasp,
    KitchenScene,
    Robot,
    RosFrame,
    Task,
    TaskFileError,
    Waypoint,
    arc,
    load_task_file,
    parse_task,
    read_yaml,
    scene_sha256,
    validate_delta,
)


TASKS: dict[str, Task] = {}


def register(task: Task) -> Task:
    TASKS[task.name] = task
    return task


def register_task_file(path: str | Path) -> Task:
    """Load a task file and register its task (get_task finds it); loading the same task again is
    a no-op, a different task under a registered name is refused."""
    task = load_task_file(path)
    have = TASKS.get(task.name)
    if have is not None and have != task:
        where = f" (from {have.task_file})" if have.task_file else ""
        raise TaskFileError(f"{task.task_file}: field 'name': a different task {task.name!r} is already registered"
                            f"{where}; give this one another name")
    return register(task) if have is None else have


def register_task_files(paths: Iterable[str | Path]) -> list[Task]:
    """:func:`register_task_file` of each path, in order."""
    return [register_task_file(p) for p in paths]


def get_task(name: str) -> Task:
    """The registered task `name`; a clear error listing the known tasks otherwise."""
    try:
        return TASKS[name]
    except KeyError:
        if name in BUILTIN_TASKS:
            raise FileNotFoundError(f"task {name!r} has no task file {ASSETS_DIR / (name + '.yaml')}: this "
                                    "installation lacks the source tree's assets/ directory") from None
        raise ValueError(f"unknown task {name!r}: choose one of {', '.join(TASKS)} "
                         "(or load your own with --task-file)") from None


def random_targets(task: Task, n: int, seed: int = 0) -> np.ndarray:
    """`n` targets (n, 6) uniform over the bounds of the task's `vary` dimensions from `seed`
    (by default RLBench's variations x, y and yaw; z, roll and pitch held at 0), the same draws
    for the same task and seed."""
    if n < 0:
        raise ValueError(f"the number of random targets must be >= 0, got {n}")
    low, high = task.bounds
    rng = np.random.default_rng([seed, sum(map(ord, task.name))])
    out = np.zeros((n, 6))
    for i in range(n):
        for k in task.vary:
            out[i, k] = rng.uniform(low[k], high[k])
    return out


def _load_builtin() -> tuple[str, ...]:
    """Register the built-in tasks from assets/ (their scenes are in ASSETS_DIR); their names.

    A task file missing from ASSETS_DIR is left out rather than failing the import: the Python
    package alone (as colcon installs it, without the source tree's assets/) still imports and
    its nodes start, and get_task names the missing file on first use."""
    for name in BUILTIN_TASKS:
        path = ASSETS_DIR / f"{name}.yaml"
        if path.is_file():
            register(parse_task(read_yaml(path), path, None))
    return BUILTIN_TASKS


TASK_NAMES: tuple[str, ...] = _load_builtin()


def describe(task: Task) -> dict[str, Any]:
    """What `difftransfer tasks` lists of a task: description, robot, control step, bounds (Δs
    names, metres and radians), which dimensions random targets vary, and its benchmark judge."""
    from ros_difftransfer.scene import scene_facts

    low, high = task.bounds
    return {
        "name": task.name, "description": task.description, "robot": task.robot.name,
        "joints": task.joint_names, "steps": task.steps, "control_dt": scene_facts(task.name).control_dt,
        "object_joint": task.object_joint, "unit": task.unit, "goal": task.goal,
        "success_threshold": task.success_threshold,
        "bounds": {n: (float(lo), float(hi)) for n, lo, hi in zip(DELTA_NAMES, low, high)},
        "vary": [DELTA_NAMES[i] for i in task.vary], "hard_target": list(task.hard_target), "budget": task.budget or None,
        "benchmark": {"suite": "franka_kitchen", "element": task.benchmark} if task.benchmark else None,
        "task_file": str(task.task_file) if task.task_file else None,
    }
