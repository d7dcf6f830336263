"""The sampling peers and DMP take a shape target through the registry (#40), each judged by a C
replay on the target shape's exact model."""

import numpy as np
import pytest

from ros_difftransfer.engine.demos import load_source
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.tasks import get_task
from ros_difftransfer.transfer.run import run_transfer

TASK = "open_drawer_handle"


def _far_handle() -> np.ndarray:
    """The handle bar 8 cm farther out, Δs = 0: the fingertip still touches it, short of the goal."""
    task = get_task(TASK)
    point = np.zeros(task.dim)
    point[6] = 0.08
    return point


@pytest.mark.parametrize("method", ["cem", "mppi"])
def test_a_sampling_peer_reaches_a_far_handle_judged_on_the_target_shape(method: str) -> None:
    task, point = get_task(TASK), _far_handle()
    r = run_transfer(task, point, method=method, seed=0, write_bag=False, config=PathSearchConfig(budget=30))
    judged = replay(task, r.actions, point)
    assert r.success and judged.success and np.isclose(r.distance, judged.distance)
    assert all(len(h.delta) == task.dim for h in r.hops)


def test_dmp_is_blind_to_the_shape_and_says_so_by_the_replay() -> None:
    """DMP adapts the demonstration's path to Δs in the object's frame; at Δs = 0 the far handle
    gets the demonstration's motion, which pulls it short, as the source actions do."""
    task, point = get_task(TASK), _far_handle()
    r = run_transfer(task, point, method="dmp", seed=0, write_bag=False)
    source = replay(task, load_source(task).actuator_targets, point)
    assert not r.success and not source.success
    assert np.isclose(r.distance, replay(task, r.actions, point).distance)
    assert abs(r.distance - source.distance) < 0.01
