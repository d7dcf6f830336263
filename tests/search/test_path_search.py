"""Tests of ros_difftransfer.search.path_search against an analytic stand-in for the transfer step.

The stand-in lives in the (dx, dy) plane (the other four dimensions have zero-width bounds):
a hop a -> b succeeds iff ‖a - b‖ < reach, b is outside every obstacle ball, a is outside
every trap ball (a trap is reachable but nothing leaves it: a dead end) and, for a "narrow"
point b, ‖a - b‖ is below its own smaller reach. A success costs
iterations proportional to the distance, a failure the whole allowance. Its actions are the
warm start with b appended, so the rows of any actions are the chain of hops that made them.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from ros_difftransfer.search import hops
from ros_difftransfer.search import q_network as qn
from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.search.hops import StepRequest
from ros_difftransfer.search.linear import linear_interpolation
from ros_difftransfer.search.path_search import path_search, sample_candidates
from ros_difftransfer.search.result import HopLog, RunResult

SCALE = np.array(PathSearchConfig().scale)
LOW = np.array([-0.1, -0.25, 0.0, 0.0, 0.0, 0.0])
HIGH = np.array([0.4, 0.25, 0.0, 0.0, 0.0, 0.0])
BOUNDS = (LOW, HIGH)
SOURCE = np.zeros(6)
TARGET = np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0])  # 3 units from the source
A_SOURCE = SOURCE[None].copy()
FAST = PathSearchConfig(
    pretrain_samples=1024, pretrain_epochs=60, pretrain_batch=128, lr_pretrain=1e-2, finetune_steps=10, n_epoch=20
)


def units(x: float, y: float) -> np.ndarray:
    """A task-space point from (dx, dy) in scaled units."""
    return np.array([x * SCALE[0], y * SCALE[1], 0.0, 0.0, 0.0, 0.0])


def dist(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm((np.asarray(a) - np.asarray(b)) / SCALE))


@dataclass
class Outcome:
    loss: float
    success: bool
    actions: np.ndarray
    iterations: int
    distance: float
    rollouts: int


@dataclass
class Call:
    start: np.ndarray
    delta: np.ndarray
    max_iterations: int
    outcome: Outcome


@dataclass
class StandIn:
    reach: float = 0.6
    obstacles: list[tuple[np.ndarray, float]] = field(default_factory=list)
    traps: list[tuple[np.ndarray, float]] = field(default_factory=list)
    narrow: list[tuple[np.ndarray, float]] = field(default_factory=list)
    per_unit: float = 20.0
    success_loss: float = 1.0  # = c_t: D agrees with D_pre where hops succeed
    failure_loss: float = 1.5
    calls: list[Call] = field(default_factory=list)

    def __call__(self, step) -> Outcome:
        a_init, delta_start, delta, max_iterations, eps_t, _ = vars(step).values()
        start = a_init[-1]
        # The search names the sub-task its warm start solves: the last row of the stand-in's actions.
        assert np.array_equal(delta_start, start), (delta_start, start)
        d = dist(start, delta)
        blocked = (
            d >= self.reach
            or any(dist(delta, c) < r for c, r in self.obstacles)
            or any(dist(start, c) < r for c, r in self.traps)
            or any(np.array_equal(delta, p) and d >= r for p, r in self.narrow)
        )
        need = 1 + math.ceil(self.per_unit * d)
        if blocked or need > max_iterations:
            outcome = Outcome(self.failure_loss, False, np.vstack([a_init, delta]), max_iterations, d, max_iterations)
        else:
            outcome = Outcome(self.success_loss, True, np.vstack([a_init, delta]), need, d, need)
        self.calls.append(Call(start.copy(), delta.copy(), max_iterations, outcome))
        return outcome


@pytest.fixture
def estimates(monkeypatch: pytest.MonkeyPatch) -> list[tuple[np.ndarray, np.ndarray]]:
    """Every Q ranking made: (candidates, estimated losses)."""
    seen: list[tuple[np.ndarray, np.ndarray]] = []
    original = qn.QPlanner.estimate

    def recording(self: qn.QPlanner, xs: np.ndarray) -> np.ndarray:
        values = original(self, xs)
        seen.append((np.array(xs, copy=True), values.copy()))
        return values

    monkeypatch.setattr(qn.QPlanner, "estimate", recording)
    return seen


@pytest.fixture
def oracle_q(monkeypatch: pytest.MonkeyPatch) -> None:
    """Rank by the exact pre-training label -r(x) with L_task = c_t, to test control flow alone."""
    monkeypatch.setattr(
        qn.QPlanner, "estimate", lambda self, xs: np.array([-self.reward(x, self.c_t) for x in np.atleast_2d(xs)])
    )


def run(hop: StandIn, config: PathSearchConfig = FAST, seed: int = 0, **kwargs) -> RunResult:
    return path_search(SOURCE, TARGET, A_SOURCE, hop, BOUNDS, config, seed=seed, **kwargs)


def test_reaches_target_on_free_space_and_warm_starts_every_hop() -> None:
    hop = StandIn()
    result = run(hop)
    assert result.success and result.reason == hops.REASON_REACHED
    assert np.array_equal(result.path[0], SOURCE) and np.array_equal(result.final_delta, TARGET)
    assert np.array_equal(result.actions, np.array(result.path))  # the chain of warm starts is the path
    assert np.array_equal(result.delta_target, TARGET) and np.isnan(result.distance)  # unjudged
    for call in hop.calls:
        assert dist(call.start, call.delta) < FAST.eps_sample
        assert np.all(call.delta >= LOW) and np.all(call.delta <= HIGH)
    assert result.iterations == sum(h.iterations for h in result.hops) == sum(c.outcome.iterations for c in hop.calls)
    assert result.rollouts == sum(c.outcome.rollouts for c in hop.calls)
    assert result.subtasks == sum(h.accepted for h in result.hops)
    assert result.rejected == len(result.hops) - result.subtasks
    assert result.method == "diff-transfer" and result.seed == 0 and result.config == FAST.to_dict()


def test_first_candidate_tried_has_lowest_q_and_each_pick_is_rescored(estimates) -> None:
    hop = StandIn(obstacles=[(units(1.5, 0.0), 0.7)])
    result = run(hop, FAST.with_(target_first=False))
    assert result.success
    assert len(estimates) == len(result.hops) == len(hop.calls)
    for (candidates, values), log in zip(estimates, result.hops, strict=True):
        k = int(np.argmin(values))
        assert np.array_equal(log.delta, candidates[k])
        assert log.q_value == pytest.approx(values[k])
    rescored = 0
    for (c0, v0), (c1, v1), log in zip(estimates, estimates[1:], result.hops, strict=False):
        if len(c1) == len(c0) - 1 and not log.accepted:  # same frame, after a fine-tune
            rest = [i for i in range(len(c0)) if not np.array_equal(c0[i], log.delta)]
            assert np.array_equal(c0[rest], c1)
            rescored += not np.allclose(v0[rest], v1)
    assert rescored > 0, "Q values of the remaining candidates never changed after fine-tuning"


def test_failed_candidates_are_dropped_and_never_retried(estimates) -> None:
    hop = StandIn(obstacles=[(units(1.5, 0.0), 0.7)])
    result = run(hop)
    failures = [i for i, h in enumerate(result.hops) if not h.accepted]
    assert failures, "the obstacle should make some hops fail"
    for i in failures:
        if i + 1 < len(estimates) and np.array_equal(hop.calls[i + 1].start, hop.calls[i].start):
            assert not any(np.array_equal(c, result.hops[i].delta) for c in estimates[i + 1][0])
    pairs = [(tuple(c.start), tuple(c.delta)) for c in hop.calls]
    assert len(pairs) == len(set(pairs))
    assert all(dist(h.delta, units(1.5, 0.0)) >= 0.7 for h in result.hops if h.accepted)


def test_dead_end_is_popped_and_the_search_still_succeeds() -> None:
    trap_center, trap_radius = units(1.5, 0.0), 0.6
    hop = StandIn(traps=[(trap_center, trap_radius)])
    config = FAST.with_(budget=20000)
    result = run(hop, config)
    assert result.success and result.backtracks >= 1
    entered = [i for i, h in enumerate(result.hops) if h.accepted and dist(h.delta, trap_center) < trap_radius]
    assert entered, "the search should have walked into the dead end first"
    i = entered[0]
    trapped = result.hops[i]
    children = [c for c in hop.calls if np.array_equal(c.start, trapped.delta)]
    assert len(children) == config.n_candidates and not any(c.outcome.success for c in children)
    after = hop.calls[i + 1 + config.n_candidates]  # the first attempt after popping the dead end
    parent = hop.calls[i].start
    assert np.array_equal(after.start, parent) and result.hops[i + 1 + config.n_candidates].depth == trapped.depth
    assert all(dist(p, trap_center) >= trap_radius for p in result.path)


def test_budget_stops_the_run_honestly() -> None:
    hop = StandIn(obstacles=[(units(1.5, 0.0), 0.7)])
    config = FAST.with_(budget=60)
    result = run(hop, config)
    assert not result.success and result.reason == hops.REASON_BUDGET
    assert result.iterations == config.budget
    used = 0
    for call in hop.calls:
        assert call.max_iterations == min(config.n_epoch, config.budget - used)
        used += call.outcome.iterations
    assert any(c.max_iterations < config.n_epoch for c in hop.calls)
    deepest = max((h for h in result.hops if h.accepted), key=lambda h: h.depth)
    assert np.array_equal(result.path[-1], deepest.delta) and result.hops[result.final_hop] is deepest
    assert np.array_equal(result.actions, np.array(result.path))
    assert np.array_equal(result.final_delta, deepest.delta)  # the Δs the final actions solve


def test_hop_fn_overrunning_its_allowance_is_an_error() -> None:
    def greedy(step: StepRequest) -> Outcome:
        return Outcome(0.0, True, step.actions, step.max_iterations + 1, 0.0, 1)

    with pytest.raises(ValueError, match="max_iterations"):
        run(greedy)


def test_non_finite_loss_is_an_error() -> None:
    def broken(step: StepRequest) -> Outcome:
        return Outcome(math.nan, False, step.actions, 1, math.nan, 1)

    with pytest.raises(ValueError, match="non-finite loss"):
        run(broken)


def test_ends_exactly_when_a_hop_at_the_target_succeeds(oracle_q) -> None:
    hop = StandIn(narrow=[(TARGET, 0.2)])  # the target joins a frame within 0.5 but is reached only within 0.2
    near = units(2.6, 0.0)
    result = path_search(near, TARGET, near[None], hop, BOUNDS, FAST)
    assert result.success
    first, last = result.hops[0], result.hops[-1]
    assert np.array_equal(first.delta, TARGET) and not first.accepted  # at the target but failed: go on
    assert last.accepted and np.array_equal(last.delta, TARGET)
    assert not any(h.accepted and dist(h.delta, TARGET) <= FAST.eps_pose for h in result.hops[:-1])
    assert np.array_equal(result.actions, hop.calls[-1].outcome.actions)
    assert result.final_hop == len(result.hops) - 1
    assert len(hop.calls) == len(result.hops)


def test_source_at_target_needs_no_hop() -> None:
    hop = StandIn()
    result = path_search(TARGET, TARGET, A_SOURCE, hop, BOUNDS, FAST)
    assert result.success and result.hops == [] and result.iterations == 0 and not hop.calls


def test_target_is_a_candidate_iff_within_eps_sample(estimates) -> None:
    hop = StandIn(narrow=[(TARGET, 0.2)])
    result = run(hop)
    assert result.success
    checked = 0
    for (candidates, _), call in zip(estimates, hop.calls, strict=True):
        if len(candidates) == FAST.n_candidates:  # a frame's first ranking: nothing tried yet
            has_target = any(np.array_equal(c, TARGET) for c in candidates)
            assert has_target == (dist(call.start, TARGET) <= FAST.eps_sample)
            checked += has_target
    assert checked > 0


def test_one_candidate_near_the_target_is_the_target() -> None:
    hop = StandIn()
    near = units(2.7, 0.0)
    result = path_search(near, TARGET, near[None], hop, BOUNDS, FAST.with_(n_candidates=1))
    assert result.success and len(result.hops) == 1 and np.array_equal(hop.calls[0].delta, TARGET)


def test_finetune_sees_the_online_dataset_only(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[list[tuple[np.ndarray, float]]] = []
    original = qn.finetune

    def recording(net, dataset, steps, lr, optimizer=None):
        seen.append([(x.copy(), r) for x, r in dataset])
        return original(net, dataset, steps, lr, optimizer)

    monkeypatch.setattr(qn, "finetune", recording)
    hop = StandIn(obstacles=[(units(1.5, 0.0), 0.7)])
    config = FAST.with_(lambda_t=2.0, lambda_d=0.5)
    result = run(hop, config)
    assert [len(d) for d in seen] == list(range(1, len(result.hops) + 1))
    for (x, r), log in zip(seen[-1], result.hops, strict=True):
        assert np.array_equal(x, log.delta)
        assert r == pytest.approx(-(2.0 * log.loss + 0.5 * dist(x, TARGET) ** 2))


def test_lambda0_is_the_same_search_without_the_task_term(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[list[tuple[np.ndarray, float]]] = []
    original = qn.finetune
    monkeypatch.setattr(
        qn, "finetune", lambda net, d, s, lr, o=None: (seen.append(list(d)), original(net, d, s, lr, o))[1]
    )
    config = FAST.with_(lambda_t=0.0)
    result = run(StandIn(), config, method=hops.METHOD_LAMBDA0)
    assert result.success and result.method == hops.METHOD_LAMBDA0 and result.config["lambda_t"] == 0.0
    assert all(r == pytest.approx(-(dist(x, TARGET) ** 2)) for x, r in seen[-1])


def test_same_seed_same_search_other_seed_other_candidates() -> None:
    obstacle = [(units(1.5, 0.0), 0.7)]
    a, b, c = (run(StandIn(obstacles=obstacle), seed=s) for s in (7, 7, 8))
    assert a.iterations == b.iterations and len(a.hops) == len(b.hops)
    for ha, hb in zip(a.hops, b.hops, strict=True):
        assert np.array_equal(ha.delta, hb.delta) and ha.iterations == hb.iterations and ha.q_value == hb.q_value
    assert not np.array_equal(a.hops[0].delta, c.hops[0].delta)


def test_should_stop_stops_promptly() -> None:
    seen: list[HopLog] = []
    hop = StandIn()
    result = run(hop, on_hop=seen.append, should_stop=lambda: len(seen) >= 3)
    assert not result.success and result.reason == hops.REASON_STOPPED
    assert len(result.hops) == len(hop.calls) == 3 and seen == result.hops

    idle = StandIn()
    result = run(idle, should_stop=lambda: True)
    assert result.reason == hops.REASON_STOPPED and not idle.calls and result.iterations == 0


def test_all_candidates_failing_exhausts_the_source() -> None:
    hop = StandIn(traps=[(SOURCE, 0.1)])
    result = run(hop)
    assert not result.success and result.reason == hops.REASON_EXHAUSTED
    assert len(result.hops) == FAST.n_candidates and result.rejected == FAST.n_candidates
    assert np.array_equal(result.actions, A_SOURCE) and len(result.path) == 1 and result.final_hop is None


def test_max_depth_stops_the_run() -> None:
    result = run(StandIn(), FAST.with_(max_depth=2))
    assert not result.success and result.reason == hops.REASON_MAX_DEPTH and len(result.path) == 3


def test_out_of_bounds_target_is_rejected() -> None:
    with pytest.raises(ValueError, match="outside the task-space bounds"):
        path_search(SOURCE, units(9.0, 0.0), A_SOURCE, StandIn(), BOUNDS, FAST)


def test_sample_candidates_stay_in_ball_and_bounds_and_keep_fixed_dims() -> None:
    rng = np.random.default_rng(0)
    corner = np.array([0.4, 0.25, 0.0, 0.0, 0.0, 0.0])
    for center in (SOURCE, corner):
        xs = sample_candidates(center, 200, 0.5, SCALE, BOUNDS, rng)
        assert xs.shape == (200, 6)
        assert np.all(np.linalg.norm((xs - center) / SCALE, axis=1) < 0.5)
        assert np.all(xs >= LOW) and np.all(xs <= HIGH) and np.all(xs[:, 2:] == 0.0)
    xs = sample_candidates(SOURCE, 2000, 0.5, SCALE, BOUNDS, rng)
    radii = np.linalg.norm(xs / SCALE, axis=1)
    assert np.mean(radii < 0.5 / math.sqrt(2)) == pytest.approx(0.5, abs=0.05)  # uniform in the 2-D ball


def test_linear_interpolation_spacing_and_success() -> None:
    hop = StandIn()
    result = linear_interpolation(SOURCE, TARGET, A_SOURCE, hop, FAST)
    assert result.success and result.reason == hops.REASON_REACHED and result.method == "linear-interpolation"
    assert len(result.hops) == 6 and np.array_equal(result.hops[-1].delta, TARGET)
    steps = [dist(a, b) for a, b in itertools.pairwise(result.path)]
    assert all(s <= FAST.eps_sample + 1e-12 for s in steps) and np.allclose(steps, steps[0])
    assert all(abs(p[1]) == 0.0 for p in result.path)
    assert all(math.isnan(h.q_value) for h in result.hops)
    assert np.array_equal(result.actions, np.array(result.path))

    odd = linear_interpolation(SOURCE, units(2.2, 0.0), A_SOURCE, StandIn(), FAST)
    assert len(odd.hops) == 5 and dist(odd.path[0], odd.path[1]) == pytest.approx(0.44)


def test_linear_interpolation_fails_on_the_obstacle() -> None:
    hop = StandIn(obstacles=[(units(1.5, 0.0), 0.7)])
    result = linear_interpolation(SOURCE, TARGET, A_SOURCE, hop, FAST)
    assert not result.success and result.reason == hops.REASON_HOP_FAILED
    assert [h.accepted for h in result.hops] == [True, False]  # 0.5 is free, 1.0 is inside the obstacle
    assert np.array_equal(result.actions, hop.calls[0].outcome.actions) and len(result.path) == 2


def test_config_records_everything_and_validates() -> None:
    config = PathSearchConfig()
    record = json.loads(json.dumps(config.to_dict()))
    assert record["scale"] == [0.1, 0.1, 0.1, 0.5236, 0.5236, 0.5236] and record["budget"] == 1500
    assert {"learning_rate", "eps_t", "n_epoch", "c_t", "hidden"} <= set(record)
    assert config.with_(lambda_t=0.0).lambda_t == 0.0 and config.lambda_t == 1.0
    with pytest.raises(ValueError, match="n_candidates"):
        PathSearchConfig(n_candidates=0)
    with pytest.raises(ValueError, match="scale"):
        PathSearchConfig(scale=(0.1, 0.1, 0.0, 0.5, 0.5, 0.5))


@pytest.mark.parametrize("target_first", [True, False])
def test_target_within_reach_is_tried_before_the_q_ranked_candidates(monkeypatch, target_first: bool) -> None:
    # a Q that ranks the target itself worst of all, as one early failure there can make it
    monkeypatch.setattr(
        qn.QPlanner,
        "estimate",
        lambda self, xs: np.array(
            [100.0 if dist(x, TARGET) <= FAST.eps_pose else dist(x, TARGET) for x in np.atleast_2d(xs)]
        ),
    )
    hop = StandIn()
    result = run(hop, FAST.with_(target_first=target_first, budget=400, max_depth=12))
    assert result.success == target_first
    tried_target = [h for h in result.hops if dist(h.delta, TARGET) <= FAST.eps_pose]
    assert bool(tried_target) == target_first


def _hop_sequence(result: RunResult) -> dict:
    return {
        "success": result.success,
        "iterations": result.iterations,
        "reason": result.reason,
        "hops": [[h.delta.tolist(), h.iterations, h.accepted, h.q_value] for h in result.hops],
    }


def test_one_parallel_candidate_is_the_sequential_search() -> None:
    """The fixture is the search before parallel_candidates existed, same stand-ins and seed."""
    expected = json.loads((Path(__file__).parents[1] / "fixtures" / "path_search_sequential.json").read_text())
    for name, hop, config in (
        ("obstacle", StandIn(obstacles=[(units(1.5, 0.0), 0.7)]), FAST),
        ("trap", StandIn(traps=[(units(1.5, 0.0), 0.6)]), FAST.with_(budget=20000)),
    ):

        def never(_hops):
            raise AssertionError("k = 1 must not batch")

        assert config.parallel_candidates == 1
        got, want = _hop_sequence(run(hop, config, seed=3, hops_fn=never)), expected[name]
        # Q values are float32 torch sums whose last digits vary with the CPU's vector kernels
        # (AVX2 against AVX-512); the path, iterations and verdicts must match exactly.
        hops = got.pop("hops")
        assert [h[:3] for h in hops] == [h[:3] for h in want["hops"]], name
        assert [h[3] for h in hops] == pytest.approx([h[3] for h in want["hops"]], rel=1e-5), name
        assert got == {k: v for k, v in want.items() if k != "hops"}, name


def test_parallel_candidates_try_the_best_ranked_as_one_batch(estimates) -> None:
    hop = StandIn(obstacles=[(units(1.5, 0.0), 0.7)])
    batches: list[list[StepRequest]] = []

    def hops_fn(steps):
        batches.append(list(steps))
        return [hop(step) for step in steps]

    config = FAST.with_(parallel_candidates=3, target_first=False)
    result = run(hop, config, hops_fn=hops_fn)
    assert result.success and result.reason == hops.REASON_REACHED
    calls = len(batches) + (len(hop.calls) - sum(len(b) for b in batches))  # batches + single hops
    assert len(result.hops) == len(hop.calls) > calls  # fewer batched calls than hops
    assert max(len(b) for b in batches) == 3
    # N counts every hop of every batch
    assert result.iterations == sum(c.outcome.iterations for c in hop.calls) <= config.budget
    # each step tried the top-3 of its Q ranking, and kept the best-ranked success
    i = 0
    for candidates, values in estimates:
        width = min(3, len(candidates))
        tried = result.hops[i : i + width]
        top = np.argsort(values, kind="stable")[:width]
        assert [h.delta.tolist() for h in tried] == [candidates[k].tolist() for k in top]
        successes = [j for j, h in enumerate(tried) if hop.calls[i + j].outcome.success]
        assert [h.accepted for h in tried] == [bool(successes) and j == successes[0] for j in range(width)]
        i += width
    assert i == len(result.hops)
    assert np.array_equal(result.final_delta, TARGET)


def test_parallel_hops_share_the_budget_left() -> None:
    hop = StandIn(obstacles=[(units(1.5, 0.0), 0.7)])
    config = FAST.with_(parallel_candidates=4, budget=70)
    result = run(hop, config)  # no hops_fn: the same semantics, one hop_fn call each
    assert not result.success and result.reason == hops.REASON_BUDGET
    assert result.iterations <= config.budget
    assert any(c.max_iterations < config.n_epoch for c in hop.calls)
