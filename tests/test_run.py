"""One real-simulation path search at small scale, judged by replay, reproducible by seed."""

import numpy as np
import pytest

from ros_difftransfer.path_search import PathSearchConfig
from ros_difftransfer.run import resolve_config, run_transfer, subtask_bounds
from ros_difftransfer.tasks import DEG, get_task
from ros_difftransfer.verify import replay

# the clock moved 4 cm away and turned 12 degrees
SMALL_CONFIG = PathSearchConfig(n_candidates=4, pretrain_samples=512, pretrain_epochs=40, budget=300, n_epoch=30)
TARGET = (0.04, 0.0, 0.0, 0.0, 0.0, 12 * DEG)


@pytest.fixture(scope="module")
def runs() -> list:
    return [run_transfer("change_clock", TARGET, method="diff-transfer", seed=s, config=SMALL_CONFIG, write_bag=False)
            for s in (0, 0, 1)]


def test_path_search_reaches_the_target_judged_by_replay(runs) -> None:
    r = runs[0]
    assert r.success and r.reason == "reached target", r.reason
    task = get_task("change_clock")
    rep = replay(task, r.actions, np.array(TARGET))
    assert rep.success and rep.distance == pytest.approx(r.distance)
    accepted = [h for h in r.hops if h.accepted]
    np.testing.assert_allclose(accepted[-1].delta, TARGET)
    assert r.iterations == sum(h.iterations for h in r.hops) <= SMALL_CONFIG.budget


def test_same_seed_same_path_and_n(runs) -> None:
    a, b, _ = runs
    assert a.iterations == b.iterations
    assert [h.delta.tolist() for h in a.hops] == [h.delta.tolist() for h in b.hops]
    np.testing.assert_array_equal(a.actions, b.actions)


def test_config_is_recorded_with_the_task_defaults(runs) -> None:
    cfg = runs[0].config
    assert cfg["n_candidates"] == 4 and cfg["eps_t"] > 0 and cfg["loss_scale"] == pytest.approx(60.0**2)
    assert cfg["learning_rate"] == get_task("change_clock").learning_rate
    assert resolve_config(get_task("change_clock"), None, "lambda0").lambda_t == 0.0


def test_learning_rate_is_the_tasks_unless_set() -> None:
    drawer = get_task("open_drawer")
    assert drawer.learning_rate < get_task("open_door").learning_rate
    assert resolve_config(drawer, None, "diff-transfer").learning_rate == drawer.learning_rate
    assert resolve_config(drawer, PathSearchConfig(learning_rate=0.03), "diff-transfer").learning_rate == 0.03
    with pytest.raises(ValueError, match="learning_rate"):
        PathSearchConfig(learning_rate=-1.0)


def test_subtasks_vary_only_what_the_target_changes() -> None:
    low, high = subtask_bounds(get_task("close_grill"), np.zeros(6), np.array([0.1, 0, 0, 0, 0, 0.2]))
    assert low[0] < 0 < high[0] and low[5] < 0 < high[5]
    assert low[1] == high[1] == 0 and low[2] == high[2] == 0 and low[4] == high[4] == 0
