"""The reachability check that chose the kitchen tasks' bounds."""

import numpy as np
import pytest

from ros_difftransfer.engine import judge, kitchen_scene, scene
from ros_difftransfer.engine import reach as kitchen
from ros_difftransfer.engine.demos import ready_at
from ros_difftransfer.engine.ready import approach_problem
from ros_difftransfer.tasks import KITCHEN_TASKS, get_task


@pytest.mark.parametrize("name", KITCHEN_TASKS)
def test_the_robot_reaches_the_handle_at_the_bounds_corners(name: str) -> None:
    """Two opposite corners of the task's bounds (all in the slow run) pass the reachability
    check that chose them; the robot docked 30 cm farther off does not."""
    task = get_task(name)
    low, high = task.bounds
    for corner in kitchen.corners(low, high)[[0, -1]]:
        assert kitchen.reach_problem(task, corner) == "", corner
    assert kitchen.reach_problem(task, np.array([0.3, -0.3, 0.0, 0.0, 0.0, 0.0])) != ""


def test_the_approach_check_finds_the_kettle_in_the_way() -> None:
    """The knob's ready posture before the start posture was the benchmark's (its joints 3-4
    rad from it) sweeps the hand through the kettle on the straight move; the chosen one does not."""
    task = get_task("kitchen_knob")
    old = np.array([2.269, 1.179, -1.847, -2.287, -2.833, 1.487, -2.353, 0.04, 0.04])
    assert "strikes kettleroot" in approach_problem(task, np.zeros(6), old)
    q_ready, err = ready_at(task, np.zeros(6))
    assert err < 1e-3 and approach_problem(task, np.zeros(6), q_ready) == ""


def test_the_start_and_reach_checks_never_read_the_benchmarks_model(monkeypatch: pytest.MonkeyPatch) -> None:
    """Only the judge reads the benchmark's unmodified model (it stands for the real world): the
    scene's build, the start posture's and the approach's checks and the reach check run with it
    gone, and still find the kettle in the knob's old approach."""

    def gone() -> None:
        raise AssertionError("the benchmark's unmodified model was read")

    monkeypatch.setattr(kitchen_scene, "unmodified_model", gone)
    monkeypatch.setattr(judge, "unmodified_model", gone)
    monkeypatch.setattr(kitchen_scene, "unmodified_spec", gone)
    monkeypatch.setattr(judge, "unmodified_spec", gone)
    scene.clear_caches()
    task = get_task("kitchen_knob")
    try:
        assert kitchen.reach_problem(task, np.array([0.05, -0.05, 0.0, 0.0, 0.0, 0.1])) == ""
        old = np.array([2.269, 1.179, -1.847, -2.287, -2.833, 1.487, -2.353, 0.04, 0.04])
        assert "strikes kettleroot" in approach_problem(task, np.zeros(6), old)
    finally:
        scene.clear_caches()


def test_the_corners_of_a_flat_box_are_counted_once() -> None:
    assert kitchen.corners(-kitchen.REACH_HALF, kitchen.REACH_HALF).shape == (8, 6)


@pytest.mark.slow
@pytest.mark.parametrize("name", KITCHEN_TASKS)
def test_the_robot_reaches_the_handle_at_every_corner_of_the_bounds(name: str) -> None:
    task = get_task(name)
    assert not [c for c in kitchen.corners(*task.bounds) if kitchen.reach_problem(task, c)]
