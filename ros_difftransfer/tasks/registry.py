"""The task registry: the paper's four articulated-object tasks, the Franka Kitchen ones, and a user's own.

The built-in tasks are the YAML files `assets/<name>.yaml`, registered here at import; a user's
own is registered by :func:`ros_difftransfer.engine.task_files.register_task_file` (the CLI's
`--task-file`, the nodes' `task_files` parameter), once its scene is checked.
"""

from __future__ import annotations

import numpy as np

from ros_difftransfer.tasks.fields import TaskFileError
from ros_difftransfer.tasks.paths import ASSETS_DIR
from ros_difftransfer.tasks.task_file import parse_task, read_yaml
from ros_difftransfer.tasks.types import Task

#: The paper's four tasks (assets/panda_arm.xml's arm, a sphere fingertip, frictionless contact).
PAPER_TASKS: tuple[str, ...] = ("close_grill", "change_clock", "open_door", "open_drawer")
#: Franka Kitchen's elements, the Franka Panda with its gripper (scenes from gymnasium-robotics).
KITCHEN_TASKS: tuple[str, ...] = ("kitchen_microwave", "kitchen_slide_cabinet", "kitchen_light_switch", "kitchen_knob")
#: Shape transfer on the paper's scenes: the object's geometry changes (issue #40's tasks).
SHAPE_TASKS: tuple[str, ...] = ("open_drawer_handle", "open_door_width", "open_drawer_handle_pose")
#: Shape transfer on a Franka Kitchen element (#40): apart from SHAPE_TASKS, whose MJX tests
#: compile every one (a kitchen scene's MJX compile takes 7-15 GB and minutes).
KITCHEN_SHAPE_TASKS: tuple[str, ...] = ("kitchen_microwave_handle",)
#: The built-in tasks, in this order: each is assets/<name>.yaml.
BUILTIN_TASKS: tuple[str, ...] = PAPER_TASKS + KITCHEN_TASKS + SHAPE_TASKS + KITCHEN_SHAPE_TASKS

TASKS: dict[str, Task] = {}


def register(task: Task) -> Task:
    """Add `task` to the registry (get_task finds it); registering the same task again is a no-op,
    a different task under a registered name is refused, naming the file that holds the first."""
    have = TASKS.get(task.name)
    if have is None:
        TASKS[task.name] = task
        return task
    if have != task:
        where = f" (from {have.task_file})" if have.task_file else ""
        raise TaskFileError(
            f"{task.task_file}: field 'name': a different task {task.name!r} is already registered"
            f"{where}; give this one another name"
        )
    return have


def get_task(name: str) -> Task:
    """The registered task `name`; a clear error listing the known tasks otherwise."""
    try:
        return TASKS[name]
    except KeyError:
        if name in BUILTIN_TASKS:
            raise FileNotFoundError(
                f"task {name!r} has no task file {ASSETS_DIR / (name + '.yaml')}: this "
                "installation lacks the source tree's assets/ directory"
            ) from None
        raise ValueError(
            f"unknown task {name!r}: choose one of {', '.join(TASKS)} (or load your own with --task-file)"
        ) from None


def random_targets(task: Task, n: int, seed: int = 0) -> np.ndarray:
    """`n` task points (n, 6 + k) uniform over the bounds of the task's `vary` dimensions of Δs
    (by default RLBench's variations x, y and yaw; z, roll and pitch held at 0) and of every
    shape parameter, from `seed`: the same draws for the same task and seed."""
    if n < 0:
        raise ValueError(f"the number of random targets must be >= 0, got {n}")
    low, high = task.bounds
    rng = np.random.default_rng([seed, sum(map(ord, task.name))])
    out = np.zeros((n, task.dim))
    dims = (*task.vary, *range(6, task.dim))
    for i in range(n):
        for k in dims:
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
