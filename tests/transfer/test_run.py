"""One real-simulation path search at small scale, judged by replay, reproducible by seed."""

import sys

import numpy as np
import pytest

from ros_difftransfer.engine.controller import limit_report
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.search.path_search import subtask_bounds
from ros_difftransfer.sim.transfer_step import default_eps_t
from ros_difftransfer.tasks import DEG, get_task
from ros_difftransfer.transfer.run import resolve_config, run_transfer

# the clock moved 4 cm away and turned 12 degrees
SMALL_CONFIG = PathSearchConfig(n_candidates=4, pretrain_samples=512, pretrain_epochs=40, budget=300, n_epoch=30)
TARGET = (0.04, 0.0, 0.0, 0.0, 0.0, 12 * DEG)


@pytest.fixture(scope="module")
def runs() -> list:
    return [
        run_transfer(
            get_task("change_clock"), TARGET, method="diff-transfer-paper", seed=s, config=SMALL_CONFIG, write_bag=False
        )
        for s in (0, 0, 1)
    ]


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


def test_learning_rate_is_the_tasks_unless_set() -> None:
    drawer = get_task("open_drawer")
    assert drawer.learning_rate < get_task("open_door").learning_rate
    assert resolve_config(drawer, None).learning_rate == drawer.learning_rate
    assert resolve_config(drawer, PathSearchConfig(learning_rate=0.03)).learning_rate == 0.03
    with pytest.raises(ValueError, match="learning_rate"):
        PathSearchConfig(learning_rate=-1.0)


def test_subtasks_vary_only_what_the_target_changes() -> None:
    low, high = subtask_bounds(get_task("close_grill"), np.zeros(6), np.array([0.1, 0, 0, 0, 0, 0.2]))
    assert low[0] < 0 < high[0] and low[5] < 0 < high[5]
    assert low[1] == high[1] == 0 and low[2] == high[2] == 0 and low[4] == high[4] == 0


def _reached(iterations: int, loss: float, success: bool = True, final_hop: int | None = None):
    from ros_difftransfer.search.result import HopLog, RunResult

    target = np.array(TARGET)
    hop = HopLog(
        hop_index=0,
        delta=target,
        iterations=iterations,
        loss=loss,
        distance=np.sqrt(loss),
        accepted=success,
        q_value=0.0,
        depth=1,
    )
    return RunResult.of_hops(
        method="diff-transfer",
        seed=0,
        delta_target=target,
        success=success,
        reason="reached target",
        actions=np.zeros((4, 7)),
        path=[np.zeros(6), target],
        hops=[hop],
        rollouts=iterations + 1,
        wall_s=0.0,
        config={},
        final_hop=final_hop,
    )


class _Hop:
    """A stand-in solver port whose transfer step records its calls and halves the loss per iteration."""

    def __init__(self) -> None:
        self.calls: list[tuple[int, float | None]] = []
        self.starts: list[list[float]] = []
        self.samplings: list = []

    def transfer_step(self, step):
        actions, delta_start, delta, max_iterations, eps_t, sampling = vars(step).values()
        from types import SimpleNamespace

        self.calls.append((max_iterations, eps_t))
        self.starts.append(list(delta_start))
        self.samplings.append(sampling)
        n = min(3, max_iterations)
        return SimpleNamespace(
            actions=actions + 1.0, loss=0.5**n, distance=0.5 ** (n / 2), iterations=n, rollouts=n + 1, success=True
        )


def test_refine_target_runs_one_more_step_at_eps_final_within_the_budget() -> None:
    from ros_difftransfer.transfer.run import refine_target

    cfg = resolve_config(get_task("change_clock"), PathSearchConfig(budget=12, n_epoch=60))
    assert cfg.eps_final < cfg.eps_t
    hop, seen = _Hop(), []
    out = refine_target(_reached(10, 1.0), np.array(TARGET), hop, cfg, seen.append)
    assert hop.calls == [(2, cfg.eps_final)]  # what the budget leaves, not n_epoch
    assert hop.starts == [list(TARGET)]  # it starts from the actions that solve the target
    assert out.iterations == 12 and out.rollouts == 11 + 3 and np.all(out.actions == 1.0)
    assert len(out.hops) == 2 and seen == [out.hops[-1]] and np.isnan(out.hops[-1].q_value)
    assert out.hops[-1].accepted and out.hops[-1].delta.tolist() == list(TARGET) and out.subtasks == 1


def test_refine_target_leaves_failures_and_a_disabled_eps_final_alone() -> None:
    from ros_difftransfer.transfer.run import refine_target

    task = get_task("change_clock")
    hop = _Hop()
    cfg = resolve_config(task, None)
    assert refine_target(_reached(10, 1.0, success=False), np.array(TARGET), hop, cfg).iterations == 10
    off = resolve_config(task, PathSearchConfig(eps_final=default_eps_t(task)))
    assert refine_target(_reached(10, 1.0), np.array(TARGET), hop, off).iterations == 10
    spent = resolve_config(task, PathSearchConfig(budget=10))
    assert refine_target(_reached(10, 1.0), np.array(TARGET), hop, spent).iterations == 10
    assert hop.calls == []
    fine = _reached(10, 0.5 * cfg.eps_final, final_hop=0)  # the hop that reached the target is already within ε_final
    assert refine_target(fine, np.array(TARGET), hop, cfg) is fine and hop.calls == []
    assert refine_target(_reached(10, 2.0 * cfg.eps_final, final_hop=0), np.array(TARGET), hop, cfg).iterations > 10


def test_refine_target_checks_its_outcome_as_a_search_hop() -> None:
    from ros_difftransfer.transfer.run import refine_target

    class _NaN(_Hop):
        def transfer_step(self, step):
            out = super().transfer_step(step)
            out.loss = float("nan")
            return out

    cfg = resolve_config(get_task("change_clock"), None)
    with pytest.raises(ValueError, match="non-finite loss"):
        refine_target(_reached(10, 1.0), np.array(TARGET), _NaN(), cfg)


def test_refine_target_refines_with_the_step_it_is_given() -> None:
    from ros_difftransfer.sim.sampling_settings import Sampling
    from ros_difftransfer.transfer.run import refine_target

    cfg = resolve_config(get_task("change_clock"), None)
    hop = _Hop()
    refine_target(_reached(10, 1.0), np.array(TARGET), hop, cfg, sampling=Sampling(seed=7))
    assert hop.samplings == [Sampling(seed=7)]


def test_a_run_reports_what_its_port_simulated() -> None:
    """The cost account of a run adds up: steps = rollouts x T, gradients among the rollouts."""
    r = run_transfer(
        get_task("change_clock"), TARGET, method="direct", config=PathSearchConfig(budget=5), write_bag=False
    )
    T = get_task("change_clock").steps
    c = r.cost
    assert c.gradient_evals == r.iterations >= 1
    assert c.rollouts == c.batched_calls == c.gradient_evals + len(r.hops)  # each step: its gradients + one replay
    assert c.forward_steps == c.rollouts * T and c.backward_steps == c.gradient_evals * T
    assert r.rollouts == c.rollouts and r.to_json()["cost"]["forward_steps"] == c.forward_steps


class _Port(_Hop):
    """A stand-in port for whole runs: every step succeeds; rollouts cost nothing."""

    def __init__(self) -> None:
        from ros_difftransfer.search.result import Cost

        super().__init__()
        self.cost = Cost()

    def transfer_step(self, step):
        self.cost.add_rollouts(1, 150)
        return super().transfer_step(step)

    def rollout_batch(self, actions, deltas):
        return np.zeros(len(actions)), np.zeros(len(actions))


class _CoarsePort(_Port):
    """A `_Port` whose hops stop between ε_final and ε_t (1.0 for Change Clock), so a run refines."""

    def transfer_step(self, step):
        out = super().transfer_step(step)
        out.loss = out.loss if step.eps_t is not None else 1.0
        return out


def test_a_checkpointed_run_goes_on_from_its_last_accepted_sub_task(tmp_path) -> None:
    from ros_difftransfer.transfer.checkpoint import Checkpoint

    far = (0.12, 0.0, 0.0, 0.0, 0.0, 0.0)  # linear: three hops of 4 cm
    seen: list[Checkpoint] = []
    whole = run_transfer(
        get_task("change_clock"), far, method="linear", port=_CoarsePort(), write_bag=False, checkpoint=seen.append
    )
    assert [len(c.hops) for c in seen] == [1, 2, 3, 4]  # after every accepted attempt (the refinement's too)
    first = Checkpoint.load(seen[0].save(tmp_path / "c.npz"))
    np.testing.assert_array_equal(first.delta, seen[0].delta)
    np.testing.assert_array_equal(first.actions, seen[0].actions)
    fields = [
        (h.hop_index, h.delta.tolist(), h.iterations, h.loss, h.distance, h.accepted, h.depth) for h in first.hops
    ]
    assert (
        fields
        == [
            (h.hop_index, h.delta.tolist(), h.iterations, h.loss, h.distance, h.accepted, h.depth) for h in seen[0].hops
        ]
        and first.cost == seen[0].cost
        and first.wall_s == seen[0].wall_s > 0
    )
    assert [c.wall_s for c in seen] == sorted(c.wall_s for c in seen)  # the run's time so far, at each save
    port = _CoarsePort()
    resumed = run_transfer(get_task("change_clock"), far, method="linear", port=port, write_bag=False, resume=first)
    assert resumed.resumed == 1 and port.starts[0] == list(first.delta)  # it starts where the checkpoint is
    assert [h.delta.tolist() for h in resumed.hops] == [h.delta.tolist() for h in whole.hops]
    assert [h.hop_index for h in resumed.hops] == list(range(len(whole.hops)))
    assert resumed.iterations == whole.iterations and [p.tolist() for p in resumed.path] == [
        p.tolist() for p in whole.path
    ]
    assert resumed.cost.rollouts == whole.cost.rollouts  # the checkpoint's cost is counted in
    assert resumed.wall_s > first.wall_s  # and its wall time


def _first_replays_fail(monkeypatch, failures: int) -> list:
    """Make the run's first `failures` C-engine replays fail (an MJX success the C engine rejects)."""
    import dataclasses

    import ros_difftransfer.transfer.run as run_module

    calls: list = []

    def judged(task, actions, delta):
        rep = replay(task, actions, delta)
        calls.append(rep)
        return dataclasses.replace(rep, success=False) if len(calls) <= failures else rep

    monkeypatch.setattr(run_module, "replay", judged)
    return calls


def test_an_mjx_success_the_c_engine_rejects_is_replanned_with_another_seed(monkeypatch) -> None:
    once = run_transfer(get_task("change_clock"), TARGET, seed=0, config=SMALL_CONFIG, write_bag=False)
    calls = _first_replays_fail(monkeypatch, 1)
    r = run_transfer(get_task("change_clock"), TARGET, seed=0, config=SMALL_CONFIG, write_bag=False)
    assert (
        len(calls) == 2
        and r.success
        and r.seed == 0
        and r.reason.endswith("after 1 re-plan (an MJX success failed its C-engine replay)")
    )
    assert len(r.hops) > len(once.hops) and r.iterations == sum(h.iterations for h in r.hops) > once.iterations
    assert r.iterations <= SMALL_CONFIG.budget  # the re-plan and its refinement share the budget
    assert [h.hop_index for h in r.hops] == list(range(len(r.hops)))
    assert r.final_hop is not None and r.final_hop >= len(once.hops)  # the final actions are the re-plan's


def test_replans_stop_at_the_config_and_skip_deterministic_methods(monkeypatch) -> None:
    calls = _first_replays_fail(monkeypatch, 10)
    r = run_transfer(get_task("change_clock"), TARGET, seed=0, config=SMALL_CONFIG.with_(replans=0), write_bag=False)
    assert len(calls) == 1 and not r.success and r.reason == "reached target"
    calls.clear()
    d = run_transfer(get_task("change_clock"), TARGET, method="direct", config=SMALL_CONFIG, write_bag=False)
    assert len(calls) == 1 and not d.success and d.reason == "reached target"  # an MJX success, not re-planned
    with pytest.raises(ValueError, match="replans must be >= 0"):
        PathSearchConfig(replans=-1)


def test_a_run_looks_its_task_up_once_and_compiles_its_scene_once(monkeypatch, tmp_path) -> None:
    """Resolve once, pass down: the caller's lookup is the run's only one, and its scene is compiled
    once for the simulator, the C replays and the bag's markers (each takes a copy)."""
    from ros_difftransfer.engine import scene
    from ros_difftransfer.tasks import registry

    lookups: list[str] = []

    class Counted(dict):
        def __getitem__(self, name: str):
            lookups.append(name)
            return super().__getitem__(name)

    parses: list[str] = []

    def profile(frame, event, arg) -> None:
        if event == "c_call" and getattr(arg, "__name__", "") == "from_xml_path":
            parses.append(frame.f_code.co_name)

    monkeypatch.setattr(registry, "TASKS", Counted(registry.TASKS))
    scene.clear_caches()
    task = get_task("change_clock")
    sys.setprofile(profile)
    try:
        r = run_transfer(task, TARGET, method="direct", config=PathSearchConfig(budget=3), out_dir=tmp_path)
    finally:
        sys.setprofile(None)
    assert r.bag is not None and lookups == ["change_clock"]
    assert parses == ["_compiled"] and scene._compiled.cache_info().misses == 1


def test_a_run_says_how_near_the_robots_limits_its_actions_come(runs) -> None:
    """The result's `limits` are the final actions' own ratios (the commanded motion, and the arm in
    the C replay), in its JSON and its summary alike."""
    r = runs[0]
    task = get_task("change_clock")
    rep = replay(task, r.actions, np.array(TARGET))
    want = limit_report(task, r.actions, robot_qvel=rep.robot_qvel)
    assert r.limits == pytest.approx(want)
    assert set(want) == {"position", "velocity", "acceleration", "jerk", "arm_velocity", "arm_acceleration"}
    assert r.to_json()["limits"] == pytest.approx(want)
    assert r.summary().limit_names == list(want)
    assert "limit" in r.line()
