"""The task layer: what a task is, its task files, the registry and pose maths (NumPy and YAML; no MuJoCo).

The names most code needs are importable from here (``from ros_difftransfer.tasks import Task, get_task``).
"""

from ros_difftransfer.tasks.fields import TaskFileError
from ros_difftransfer.tasks.paths import ASSETS_DIR, BAGS_DIR, kitchen_model_path
from ros_difftransfer.tasks.registry import (
    BUILTIN_TASKS,
    KITCHEN_SHAPE_TASKS,
    KITCHEN_TASKS,
    PAPER_TASKS,
    SHAPE_TASKS,
    TASK_NAMES,
    TASKS,
    get_task,
    random_targets,
    register,
)
from ros_difftransfer.tasks.robots import FRANKA_KITCHEN, PANDA_ARM, ROBOT_HOME, ROBOT_JOINTS, ROBOTS, Robot
from ros_difftransfer.tasks.task_file import parse_task, read_yaml
from ros_difftransfer.tasks.types import (
    DEG,
    DELTA_NAMES,
    Camera,
    Grasp,
    KitchenScene,
    RosFrame,
    ShapeEffect,
    ShapeError,
    ShapeParameter,
    Task,
    Waypoint,
    shape_point,
    validate_delta,
)

__all__ = [
    "ASSETS_DIR",
    "BAGS_DIR",
    "BUILTIN_TASKS",
    "DEG",
    "DELTA_NAMES",
    "FRANKA_KITCHEN",
    "KITCHEN_SHAPE_TASKS",
    "KITCHEN_TASKS",
    "PANDA_ARM",
    "PAPER_TASKS",
    "SHAPE_TASKS",
    "ROBOTS",
    "ROBOT_HOME",
    "ROBOT_JOINTS",
    "TASKS",
    "TASK_NAMES",
    "Camera",
    "Grasp",
    "KitchenScene",
    "Robot",
    "RosFrame",
    "ShapeEffect",
    "ShapeError",
    "ShapeParameter",
    "Task",
    "TaskFileError",
    "Waypoint",
    "get_task",
    "kitchen_model_path",
    "parse_task",
    "random_targets",
    "read_yaml",
    "register",
    "shape_point",
    "validate_delta",
]
