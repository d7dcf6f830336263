"""Declaring and reading a node's ROS parameters, and the task files every task-serving node loads."""

from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from ros_difftransfer.engine.task_files import register_task_files


def declare(node: Node, name: str, default: Any, description: str = "") -> Any:
    """Declare a parameter and return its value (a params-file value if given, else ``default``).

    An empty list in a YAML params file reaches rclpy as an uninitialised parameter; that, and
    an empty string array, give ``default``'s empty list.
    """
    descriptor = ParameterDescriptor(description=description)
    if isinstance(default, (list, tuple)) and not default:
        # rclpy would type an empty list as a byte array: declare a string array, set it if unset.
        node.declare_parameter(name, Parameter.Type.STRING_ARRAY, descriptor)
        try:
            _ = node.get_parameter(name).value  # raises while the parameter is unset
        except ParameterUninitializedException:
            node.set_parameters([Parameter(name, Parameter.Type.STRING_ARRAY, [])])
    else:
        node.declare_parameter(name, list(default) if isinstance(default, tuple) else default, descriptor)
    return param(node, name, default)


#: The parameter of every node that serves tasks: a user's own task files, loaded at start.
TASK_FILES_PARAMETER = {
    "task_files": ([], "task YAML files to load at start, besides the built-in tasks (README: Your own task)"),
}


def load_task_files(node: Node) -> list[str]:
    """Register the tasks of the node's ``task_files`` parameter; their names. A bad file raises
    TaskFileError naming the file and the field, so the node does not start."""
    return [task.name for task in register_task_files(p for p in param(node, "task_files", []) if p)]


def param(node: Node, name: str, default: Any = None) -> Any:
    """A parameter's current value; ``default`` when it is unset."""
    try:
        value = node.get_parameter(name).value
    except ParameterUninitializedException:
        return default
    if value is None:
        return default
    return list(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else value
