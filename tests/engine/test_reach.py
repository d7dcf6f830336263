"""The reachability check that chose the kitchen tasks' bounds."""

import numpy as np
import pytest

from ros_difftransfer.engine import reach as kitchen
from ros_difftransfer.tasks import KITCHEN_TASKS, get_task


@pytest.mark.parametrize("name", KITCHEN_TASKS)
def test_the_robot_reaches_the_handle_at_the_bounds_corners(name: str) -> None:
    """Two opposite corners of the task's bounds (all 64 in the slow run) pass the reachability
    check that chose them; a handle moved 30 cm away and 30 cm up, out of the arm's reach, does not."""
    task = get_task(name)
    low, high = task.bounds
    for corner in kitchen.corners(low, high)[[0, 63]]:
        assert kitchen.reach_problem(task, corner) == "", corner
    far = np.array([0.0, 0.3, 0.3, 0.0, 0.0, 0.0])
    assert "misses the handle" in kitchen.reach_problem(task, far)


@pytest.mark.slow
@pytest.mark.parametrize("name", KITCHEN_TASKS)
def test_the_robot_reaches_the_handle_at_every_corner_of_the_bounds(name: str) -> None:
    task = get_task(name)
    assert not [c for c in kitchen.corners(*task.bounds) if kitchen.reach_problem(task, c)]
