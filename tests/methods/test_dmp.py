"""The DMP baseline: it reproduces the source at Δs = 0 and solves a small target, judged by the C engine."""

import numpy as np
import pytest

from ros_difftransfer.engine.demos import load_source
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.methods import get_method
from ros_difftransfer.methods.dmp import dmp_transfer
from ros_difftransfer.tasks import DEG, get_task
from ros_difftransfer.transfer.run import run_transfer

TASK = "open_door"
NEAR = (0.03, -0.03, 0.0, 0.0, 0.0, 10 * DEG)  # the source actions miss the goal by 5° here


def test_at_the_source_pose_the_dmp_reproduces_the_replayed_fingertip_path() -> None:
    task = get_task(TASK)
    out = dmp_transfer(task, load_source(task), np.zeros(6))
    assert out.path.shape == out.source_path.shape == (task.steps + 1, 3)
    assert np.abs(out.path - out.source_path).max() < 0.01  # metres
    assert replay(task, out.actions, np.zeros(6)).success


def test_the_path_moves_with_the_object_but_starts_where_the_robot_is() -> None:
    task = get_task(TASK)
    at_source = dmp_transfer(task, load_source(task), np.zeros(6))
    moved = dmp_transfer(task, load_source(task), np.array(NEAR))
    np.testing.assert_allclose(moved.path[0], at_source.source_path[0], atol=1e-12)
    end_shift = moved.path[-1] - at_source.path[-1]
    assert np.linalg.norm(end_shift) > 0.02  # the goal went with the object (3 cm, 10°)


def test_dmp_solves_a_small_target_with_no_gradient_iteration() -> None:
    method = get_method("dmp")
    assert not method.stochastic and not method.refine and method.label == "DMP"
    r = run_transfer(get_task(TASK), NEAR, method="dmp", seed=0, write_bag=False)
    assert r.success, f"{r.reason}, d {r.distance}"
    assert r.iterations == 0 and r.iterations_offline == 0
    assert r.cost.rollouts == 0 and r.cost.gradient_evals == 0  # nothing through the port
    assert r.distance == pytest.approx(replay(get_task(TASK), r.actions, np.array(NEAR)).distance)
    assert r.config["dmp"]["ik_solves"] == get_task(TASK).steps


def test_where_the_robot_docks_off_the_path_starts_with_it_and_ends_where_the_kitchen_is() -> None:
    """A kitchen Δs moves the robot, not the handle: the DMP's path starts at the moved robot's
    fingertip and ends at the source's goal in the kitchen, which stays put."""
    task = get_task("kitchen_slide_cabinet")
    docked = np.array([0.06, -0.04, 0.0, 0.0, 0.0, 12 * DEG])
    at_source = dmp_transfer(task, load_source(task), np.zeros(6))
    moved = dmp_transfer(task, load_source(task), docked)
    assert np.linalg.norm(moved.path[0] - at_source.path[0]) > 0.05  # the start went with the robot
    assert np.linalg.norm(moved.path[-1] - at_source.source_path[-1]) < 0.01  # the goal stayed
