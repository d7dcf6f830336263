"""The robots' start postures: the kitchen's is the benchmark's own, read from the installed package."""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import numpy as np

from ros_difftransfer.tasks import KITCHEN_TASKS, get_task
from ros_difftransfer.tasks.robots import FRANKA_KITCHEN


def benchmark_init_qpos() -> np.ndarray:
    """`KitchenEnv`'s `robot_env.init_qpos`, parsed from the installed kitchen_env.py."""
    spec = importlib.util.find_spec("gymnasium_robotics")
    assert spec is not None and spec.submodule_search_locations
    source = Path(next(iter(spec.submodule_search_locations)), "envs", "franka_kitchen", "kitchen_env.py")
    for node in ast.walk(ast.parse(source.read_text())):
        if isinstance(node, ast.Assign) and ast.unparse(node.targets[0]) == "self.robot_env.init_qpos":
            return np.array(ast.literal_eval(node.value.args[0]))  # type: ignore[attr-defined]
    raise AssertionError(f"{source} sets no robot_env.init_qpos")


def test_kitchen_start_is_the_benchmarks_inside_the_joint_ranges() -> None:
    low, high, *_ = FRANKA_KITCHEN.limits.arrays()
    start = benchmark_init_qpos()[:9]
    assert np.allclose(FRANKA_KITCHEN.home, np.clip(start, low, high), atol=1e-8)
    assert np.count_nonzero(np.abs(FRANKA_KITCHEN.home - start) > 1e-8) == 2  # joint 2 and a finger
    for name in KITCHEN_TASKS:
        task = get_task(name)
        assert task.moves_robot and np.array_equal(task.home, FRANKA_KITCHEN.home)
