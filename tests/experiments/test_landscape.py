"""The Q landscape: Q rebuilt from a result bag equals the search's own, and its plot is written."""

import numpy as np
import pytest
import torch

from ros_difftransfer.cli import main
from ros_difftransfer.experiments.landscape import landscape, plot_landscape, rebuild_from_bag
from ros_difftransfer.search import path_search as ps
from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.search.path_search import path_search, rebuild_q
from ros_difftransfer.search.q_network import QPlanner
from ros_difftransfer.search.task_space import scaled_norm
from ros_difftransfer.tasks import DEG, get_task  # noqa: E402
from ros_difftransfer.transfer.run import run_transfer

TINY = PathSearchConfig(
    pretrain_samples=128, pretrain_epochs=5, finetune_steps=5, n_candidates=4, budget=40, n_epoch=5, eps_sample=0.3
)
SMALL = PathSearchConfig(pretrain_samples=256, pretrain_epochs=20, budget=120, n_epoch=40)
NEAR = (0.03, -0.03, 0.0, 0.0, 0.0, 10 * DEG)


@pytest.fixture
def planners(monkeypatch: pytest.MonkeyPatch) -> list[QPlanner]:
    """Every QPlanner the path search makes, so a test can compare with the search's own Q."""
    made: list[QPlanner] = []

    class Recording(QPlanner):
        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            made.append(self)

    monkeypatch.setattr(ps, "QPlanner", Recording)
    return made


def same_q(a: QPlanner, b: QPlanner) -> bool:
    sa, sb = a.net.state_dict(), b.net.state_dict()
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


class FakeHop:
    """A deterministic transfer step: a hop succeeds when it is short, its loss grows with yaw."""

    def __init__(self, loss_scale: float) -> None:
        self.loss_scale = loss_scale

    def __call__(self, step):
        actions, delta_start, delta_next, max_iterations, eps_t, _ = vars(step).values()
        short = scaled_norm(delta_next - delta_start, TINY.scale) < 0.25
        loss = self.loss_scale * (0.01 + abs(float(delta_next[5]))) * (1.0 if short else 30.0)
        return type(
            "Out", (), dict(loss=loss, success=bool(short), actions=actions, iterations=2, distance=0.0, rollouts=2)
        )()


def test_the_rebuilt_q_equals_the_search_q_after_its_hops(planners: list[QPlanner]) -> None:
    config = TINY.with_(loss_scale=900.0)
    target = np.array([0.06, -0.04, 0.0, 0.0, 0.0, 20 * DEG])
    low, high = -0.15 * np.ones(6), 0.15 * np.ones(6)
    low[5], high[5] = -45 * DEG, 45 * DEG
    res = path_search(np.zeros(6), target, np.zeros((5, 7)), FakeHop(900.0), (low, high), config, seed=3)
    assert len(res.hops) >= 3 and any(not h.accepted for h in res.hops)
    (searched,) = planners
    rebuilt = rebuild_q(target, (low, high), config, 3, [(h.delta, h.loss) for h in res.hops])
    assert same_q(rebuilt, searched) and len(rebuilt.dataset) == len(res.hops)
    points = np.random.default_rng(0).uniform(low, high, (50, 6))
    assert np.array_equal(rebuilt.estimate(points), searched.estimate(points))
    one_short = rebuild_q(target, (low, high), config, 3, [(h.delta, h.loss) for h in res.hops[:-1]])
    other_seed = rebuild_q(target, (low, high), config, 4, [(h.delta, h.loss) for h in res.hops])
    assert not same_q(one_short, searched) and not same_q(other_seed, searched)


def test_the_landscape_of_a_real_run_has_the_runs_q_and_is_drawn(planners: list[QPlanner], tmp_path) -> None:
    r = run_transfer(get_task("open_door"), NEAR, method="diff-transfer-paper", seed=1, config=SMALL, out_dir=tmp_path)
    assert r.success and len(r.hops) >= 2
    searched = planners[-1]
    planner, source, target, summary, _ = rebuild_from_bag(r.bag)
    assert same_q(planner, searched) and summary.method == "diff-transfer-paper"
    np.testing.assert_array_equal(target, np.array(NEAR))
    land = landscape(r.bag, resolution=9)
    assert land.q.shape == (9, 9) and np.all(np.isfinite(land.q))
    np.testing.assert_allclose(land.path[0], [1.0, 1.0])  # Δs_source is the top right corner
    assert land.u[0] <= 0.0 <= 1.0 <= land.u[-1] and land.v[0] <= 0.0 <= 1.0 <= land.v[-1]
    out = plot_landscape(r.bag, tmp_path / "land.png", resolution=9)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000
    assert main(["plot", "landscape", str(r.bag), "--out", str(tmp_path / "cli.png"), "--resolution", "5"]) == 0
    assert (tmp_path / "cli.png").exists()


def test_a_bag_of_a_method_without_q_is_refused(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    r = run_transfer(get_task("open_door"), NEAR, method="dmp", out_dir=tmp_path)
    with pytest.raises(ValueError, match="has no Q-network"):
        landscape(r.bag)
    assert main(["plot", "landscape", str(r.bag)]) == 2
    assert "method 'dmp', which has no Q-network" in capsys.readouterr().err
