"""Many targets at once (run_transfer_many, transfer-many) and speculative candidates, on real MJX."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.sim.simulator import get_simulator
from ros_difftransfer.tasks import DEG, get_task
from ros_difftransfer.transfer.coordinator import lockstep_shapes
from ros_difftransfer.transfer.many import run_transfer_many
from ros_difftransfer.transfer.run import local_port, resolve_config, run_transfer
from ros_difftransfer.transfer.targets import read_targets

TASK = "open_door"  # its batches of 2 gradients and of 8 and 16 rollouts are compiled by other tests too
#: Small and quick: the sampling hops' populations of 8.
SMALL = PathSearchConfig(
    pretrain_samples=256,
    pretrain_epochs=20,
    budget=120,
    n_epoch=40,
    hop_population=8,
    elites=2,
    line_steps=4,
    probe_iterations=6,
)
#: The hard target: the probe reaches it after a few sampled iterations.
HARD = tuple(get_task(TASK).hard_target)
#: Its probe stalls; a path of sub-tasks reaches it.
DETOUR = (-0.04, 0.04, 0.0, 0.0, 0.0, -12 * DEG)


def _summary(r) -> tuple:
    return r.success, r.iterations, [(h.iterations, h.accepted) for h in r.hops]


@pytest.fixture(scope="module")
def sequential() -> list:
    return [run_transfer(get_task(TASK), t, seed=0, config=SMALL, write_bag=False) for t in (HARD, DETOUR)]


def test_the_targets_need_work(sequential) -> None:
    hard, detour = sequential
    assert hard.success and hard.iterations > 1
    assert detour.success and len(detour.hops) > 2 and not detour.hops[0].accepted  # the probe stalled


@pytest.mark.parametrize("schedule", ["lockstep", "hops"])
def test_many_targets_at_once_equal_the_sequential_runs(sequential, schedule: str, tmp_path: Path) -> None:
    done = []
    # patience_s=inf: each step waits for both threads, so which calls they share does not depend
    # on timing (with the default 0.05 s, a thread still pretraining on a loaded machine missed
    # its partner's steps: 30 calls against 29 alone in one full run).
    many = run_transfer_many(
        get_task(TASK),
        [HARD, DETOUR],
        seed=0,
        config=SMALL,
        schedule=schedule,
        out_dir=tmp_path,
        on_done=lambda o: done.append(o.index),
        patience_s=math.inf,
    )
    assert sorted(done) == [0, 1] and many.successes == 2
    for outcome, alone in zip(many.outcomes, sequential, strict=True):
        assert outcome.error is None
        assert _summary(outcome.result) == _summary(alone)
        assert outcome.result.distance == pytest.approx(alone.distance, abs=1e-3)
    bags = sorted(p.name for p in tmp_path.iterdir())
    assert len(bags) == 2 and "_t000_" in bags[0] and "_t001_" in bags[1]  # a bag per target
    # fewer simulator calls than the runs made alone (which share none)
    assert many.calls < sum(r.cost.batched_calls for r in sequential)


@pytest.mark.parametrize("method", [None, "diff-transfer-paper"])
def test_a_lockstep_run_calls_only_the_batch_sizes_of_its_shapes(method, monkeypatch) -> None:
    """What lockstep_shapes lists is what a benchmark precompiles: a size outside it would be a
    compile of a minute inside the timed run (it was, for gradient-hop methods, whose rollouts
    come one row at a time, not in units of a sampling population)."""
    sim = get_simulator(get_task(TASK))
    seen: dict[str, set[int]] = {"gradients": set(), "rollouts": set()}

    def recording(kind: str, call):
        def wrapped(actions, deltas):
            seen[kind].add(len(actions))
            return call(actions, deltas)

        return wrapped

    monkeypatch.setattr(sim, "value_and_grad_batch", recording("gradients", sim.value_and_grad_batch))
    monkeypatch.setattr(sim, "rollout_batch", recording("rollouts", sim.rollout_batch))
    config = SMALL.with_(budget=40)
    many = run_transfer_many(get_task(TASK), [HARD, DETOUR], method=method, seed=0, config=config, write_bag=False)
    assert all(o.error is None for o in many.outcomes)
    shapes = lockstep_shapes(resolve_config(get_task(TASK), config), 2, method)
    assert seen["gradients"] | seen["rollouts"], "the run made no batched call"
    assert seen["gradients"] <= set(shapes.sizes()), (seen, shapes)
    assert seen["rollouts"] <= set(shapes.rollout_sizes()), (seen, shapes)
    assert shapes.unit == (1 if method else config.hop_population)


class _CountingPort:
    """This process's port, counting the hops it is asked for and the calls they came in."""

    def __init__(self, port) -> None:
        self.port, self.calls, self.hops = port, 0, 0

    def __getattr__(self, name):
        return getattr(self.port, name)

    def transfer_step(self, *args, **kwargs):
        self.calls, self.hops = self.calls + 1, self.hops + 1
        return self.port.transfer_step(*args, **kwargs)

    def transfer_steps(self, requests):
        self.calls, self.hops = self.calls + 1, self.hops + len(requests)
        return self.port.transfer_steps(requests)


def test_parallel_candidates_batch_the_hops_and_count_every_iteration() -> None:
    config = SMALL.with_(parallel_candidates=2)
    port = _CountingPort(local_port(get_task(TASK), resolve_config(get_task(TASK), config)))
    r = run_transfer(get_task(TASK), DETOUR, seed=0, config=config, port=port, write_bag=False)
    assert r.success, r.reason
    assert port.hops == len(r.hops) > port.calls  # fewer batched hop calls than hops
    assert r.iterations == sum(h.iterations for h in r.hops) <= config.budget


def test_bad_target_rows_are_reported_by_line_and_skipped(tmp_path: Path) -> None:
    task = get_task(TASK)
    path = tmp_path / "targets.txt"
    path.write_text(
        "# dx dy dz droll dpitch dyaw\n"
        f"{' '.join(map(str, HARD))}\n"
        "0.01, 0.02, 0, 0, 0\n"  # 5 numbers
        "\n"
        "0.01 0.02 0 0 0 x\n"  # not a number
        "0.9 0 0 0 0 0\n"  # outside the bounds
        f"{','.join(map(str, DETOUR))}  # a comment\n"
    )
    rows = read_targets(path, task)
    assert rows.lines == [2, 7] and len(rows.targets) == 2
    np.testing.assert_allclose(rows.targets[1], DETOUR)
    assert [p.split(":")[1] for p in rows.problems] == ["3", "5", "6"]
    assert "6 values" in rows.problems[0] and "not 6 numbers" in rows.problems[1] and "bounds" in rows.problems[2]
    with pytest.raises(FileNotFoundError):
        read_targets(tmp_path / "nope.txt", task)


def test_transfer_many_cli_runs_the_good_rows_and_prints_a_json_line_each(tmp_path: Path, capsys) -> None:
    from ros_difftransfer import cli

    path = tmp_path / "targets.csv"
    path.write_text(f"{','.join(map(str, HARD))}\nnot a row\n")
    code = cli.main(
        [
            "transfer-many",
            "--task",
            TASK,
            "--targets",
            str(path),
            "--budget",
            "12",
            "--json",
            "--out",
            str(tmp_path / "bags"),
        ]
    )
    out = capsys.readouterr()
    assert code == 1  # a bad row was skipped
    assert f"{path}:2: not 6 numbers" in out.err and "skipped" in out.err
    lines = [json.loads(line) for line in out.out.splitlines()]
    assert len(lines) == 1 and lines[0]["task"] == TASK and Path(lines[0]["bag"]).exists()
    assert lines[0]["delta_target"] == pytest.approx(list(HARD))
    for key in ("success", "iterations", "distance", "path", "cost", "params"):
        assert key in lines[0]


def test_targets_outside_the_bounds_are_refused_before_anything_runs() -> None:
    with pytest.raises(ValueError, match="target 1: .*outside the bounds"):
        run_transfer_many(get_task(TASK), [HARD, (0.9, 0, 0, 0, 0, 0)], config=SMALL, write_bag=False)
