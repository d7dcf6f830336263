"""Tests of ros_difftransfer.search.q_network: the Q-function network, its reward, pre-training and fine-tuning."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ros_difftransfer.search import q_network as qn
from ros_difftransfer.search.q_network import QNetwork, QPlanner, finetune, pretrain, reward

SCALE = np.array(qn.DEFAULT_SCALE)
LOW = np.array([-0.15, -0.15, -0.05, 0.0, -0.0873, -1.5708])
HIGH = np.array([0.15, 0.15, 0.05, 0.0, 0.0873, 1.5708])  # droll has zero width: fixed
BOUNDS = (LOW, HIGH)
TARGET = np.array([0.1, -0.05, 0.0, 0.0, 0.0, 0.8])


def test_reward_is_the_papers_equation_in_the_scaled_norm() -> None:
    x = np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.5236])
    target = np.zeros(6)
    assert reward(0.3, x, target, 2.0, 0.5, SCALE) == pytest.approx(-(2.0 * 0.3 + 0.5 * 2.0))
    assert reward(0.3, x, target, 0.0, 1.0, SCALE) == pytest.approx(-2.0)
    assert qn.scaled_norm(x - target, SCALE) == pytest.approx(np.sqrt(2.0))


def test_inputs_are_normalised_by_the_bounds_and_fixed_dims_are_ignored() -> None:
    net = QNetwork(BOUNDS)
    z = net.normalize(torch.tensor(np.stack([LOW, HIGH, (LOW + HIGH) / 2]), dtype=torch.float32))
    free = HIGH > LOW
    assert torch.allclose(z[0, free], torch.tensor(-1.0)) and torch.allclose(z[1, free], torch.tensor(1.0))
    assert torch.all(z[:, ~free] == 0) and torch.allclose(z[2], torch.tensor(0.0))
    x = TARGET.copy()
    moved = x.copy()
    moved[3] = 0.7  # the fixed dimension
    assert net.estimate(x) == pytest.approx(net.estimate(moved))
    linears = [m for m in net.mlp if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(6, 64), (64, 64), (64, 1)]


def test_pretraining_makes_q_lowest_at_the_target() -> None:
    net = QNetwork(BOUNDS, seed=3)
    mse = pretrain(
        net,
        BOUNDS,
        TARGET,
        c_t=1.0,
        lambda_t=1.0,
        lambda_d=1.0,
        scale=SCALE,
        n_samples=2048,
        epochs=200,
        lr=1e-3,
        rng=np.random.default_rng(0),
    )
    far = np.array([-0.15, 0.15, 0.05, 0.0, -0.0873, -1.5708])
    ray = TARGET + np.linspace(0.0, 1.0, 6)[:, None] * (far - TARGET)
    q = net.estimate(ray)
    assert q[0] < q[-1] and np.all(np.diff(q) > 0), f"Q should grow away from the target along a ray: {q}"
    expected = np.array([-reward(1.0, x, TARGET, 1.0, 1.0, SCALE) for x in ray])
    assert np.max(np.abs(q - expected)) < 0.1 * np.ptp(expected), (q, expected)
    assert mse < 0.05 * np.var(expected)


def test_same_seed_same_network_and_global_rng_untouched() -> None:
    state = torch.get_rng_state()
    threads = torch.get_num_threads()
    nets = [QNetwork(BOUNDS, hidden=(16, 16), seed=s) for s in (5, 5, 6)]
    for net in nets[:2]:
        pretrain(net, BOUNDS, TARGET, 1.0, 1.0, 1.0, SCALE, 256, 5, 1e-3, np.random.default_rng(1))
    probe = np.random.default_rng(2).uniform(LOW, HIGH, size=(8, 6))
    assert np.array_equal(nets[0].estimate(probe), nets[1].estimate(probe))
    assert not torch.equal(nets[0].mlp[0].weight, nets[2].mlp[0].weight)
    assert torch.equal(torch.get_rng_state(), state)
    assert torch.get_num_threads() == threads


def test_finetune_fits_the_online_dataset() -> None:
    net = QNetwork(BOUNDS, hidden=(16, 16))
    pretrain(net, BOUNDS, TARGET, 1.0, 1.0, 1.0, SCALE, 256, 20, 1e-2, np.random.default_rng(0))
    hard = TARGET * 0.5
    dataset = [(hard, reward(9.0, hard, TARGET, 1.0, 1.0, SCALE))]
    before = float(net.estimate(hard))
    finetune(net, dataset, steps=200, lr=1e-2)
    after = float(net.estimate(hard))
    assert after > before + 4.0 and after == pytest.approx(-dataset[0][1], abs=0.5)
    with pytest.raises(ValueError, match="non-empty dataset"):
        finetune(net, [], steps=1, lr=1e-3)


def test_planner_keeps_d_and_one_optimizer() -> None:
    planner = QPlanner(BOUNDS, TARGET, hidden=(16, 16), finetune_steps=3, lambda_t=2.0)
    planner.pretrain(256, 5, 1e-3, np.random.default_rng(0))
    optimizer = planner.optimizer
    xs = np.random.default_rng(1).uniform(LOW, HIGH, size=(3, 6))
    for i, x in enumerate(xs, start=1):
        r = planner.observe(x, l_task=0.5)
        assert r == pytest.approx(reward(0.5, x, TARGET, 2.0, 1.0, SCALE))
        assert len(planner.dataset) == i and planner.optimizer is optimizer
    steps = {int(s["step"]) for s in optimizer.state.values()}
    assert steps == {3 * len(xs)}  # Adam's state carried across the three fine-tunes
    assert planner.estimate(xs).shape == (3,)


def test_bad_arguments_are_rejected() -> None:
    with pytest.raises(ValueError, match="shape"):
        QNetwork((LOW[:5], HIGH[:5]))
    with pytest.raises(ValueError, match="low must be <= high"):
        QNetwork((HIGH, LOW))
    with pytest.raises(ValueError, match="hidden"):
        QNetwork(BOUNDS, hidden=())


def test_pretraining_in_a_process_pool_gives_the_same_network() -> None:
    """run_transfer_many pretrains in worker processes: the same bits as in this thread."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    bounds = (np.array([-0.1, -0.1, 0, 0, 0, -0.5]), np.array([0.1, 0.1, 0, 0, 0, 0.5]))
    target = np.array([0.05, -0.05, 0, 0, 0, 0.3])

    def planner() -> qn.QPlanner:
        return qn.QPlanner(bounds, target, hidden=(16, 16), seed=3)

    here, rng_here = planner(), np.random.default_rng(5)
    mse_here = here.pretrain(128, 5, 1e-2, rng_here, 32)
    there, rng_there = planner(), np.random.default_rng(5)
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool, qn.pretrain_in(pool):
        mse_there = there.pretrain(128, 5, 1e-2, rng_there, 32)
    assert mse_there == mse_here
    for a, b in zip(here.net.state_dict().values(), there.net.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    assert rng_there.random() == rng_here.random()  # advanced alike
    there.observe(target, 0.1)  # the fine-tuning optimizer still holds the network's parameters
    here.observe(target, 0.1)
    for a, b in zip(here.net.state_dict().values(), there.net.state_dict().values(), strict=True):
        assert torch.equal(a, b)
