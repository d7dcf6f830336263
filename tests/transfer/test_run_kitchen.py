"""A Franka Kitchen transfer to a held-out Δs, passed by the scene's judge and the benchmark's own."""

import gc
from collections.abc import Iterator

import jax
import numpy as np
import pytest

from ros_difftransfer.engine.judge import judge
from ros_difftransfer.engine.scene import scene_facts
from ros_difftransfer.sim.simulator import get_simulator
from ros_difftransfer.tasks import KITCHEN_TASKS, get_task
from ros_difftransfer.transfer.run import run_transfer


def _release_compiled() -> None:
    get_simulator.cache_clear()
    jax.clear_caches()
    gc.collect()


@pytest.fixture(autouse=True)
def _one_compiled_kitchen_at_a_time() -> Iterator[None]:
    """A kitchen task's compiled gradient takes gigabytes, and the suite runs in one process
    beside the earlier tests' compiled tasks (24 GB in CI): each kitchen transfer starts and
    ends with the process's simulators and JAX's compiled functions released."""
    _release_compiled()
    yield
    _release_compiled()


@pytest.mark.parametrize("name", KITCHEN_TASKS)
def test_a_transfer_to_a_small_held_out_delta_passes_both_judges(name: str) -> None:
    """The default method to half the task's default target: the project's C replay and the
    benchmark's own rule on its unmodified model both pass the transferred actions."""
    task = get_task(name)
    target = 0.5 * np.asarray(task.hard_target)
    run = run_transfer(get_task(name), target, seed=0, write_bag=False)
    assert run.success and run.distance <= task.success_threshold, run.reason
    assert run.benchmark == task.benchmark and run.benchmark_success, run.benchmark_distance
    again = judge(task, run.actions, target, scene_facts(get_task(name)).control_dt)
    assert again.success and again.distance == pytest.approx(run.benchmark_distance)
