"""The held-out protocol: seeded targets over the whole task space, a plan that resumes, records."""

import json
from pathlib import Path

import numpy as np
import pytest

from ros_difftransfer.engine import judge as kitchen
from ros_difftransfer.experiments import protocol
from ros_difftransfer.experiments import traces as traces_module
from ros_difftransfer.sim.machine import cpu_model
from ros_difftransfer.tasks import TASK_NAMES, get_task


def test_targets_are_seeded_uniform_over_the_bounds_plus_the_hard_one() -> None:
    for name in TASK_NAMES:
        task = get_task(name)
        targets = protocol.held_out_targets(task, 20)
        assert [t.id for t in targets] == [f"t{i:02d}" for i in range(20)] + ["hard"]
        assert targets == protocol.held_out_targets(task, 20)  # fixed by the seed
        deltas = np.array([t.delta for t in targets[:-1]])
        low, high = task.bounds
        assert np.all(deltas >= low) and np.all(deltas <= high)
        # A task point is Δs then a shape task's σ: the varied dimensions are its vary (x, y, yaw
        # for a pose task; a kitchen robot docks on a flat floor) and every shape parameter.
        assert deltas.shape == (20, task.dim)
        varied = (*task.vary, *range(6, task.dim))
        fixed = [k for k in range(task.dim) if k not in varied]
        assert np.all(deltas[:, fixed] == 0) and all(len(np.unique(deltas[:, k])) == 20 for k in varied)
        assert task.vary == (0, 1, 5) if not task.shape else varied
        assert targets[-1].delta == tuple(task.hard_target) and len(targets[-1].delta) == task.dim
    shaped = [get_task(n) for n in TASK_NAMES if get_task(n).shape]
    assert shaped and all(len(protocol.held_out_targets(t, 1)[0].delta) == 6 + len(t.shape) for t in shaped)
    grill, clock = (protocol.held_out_targets(get_task(n), 3) for n in ("close_grill", "change_clock"))
    assert grill[0].delta != clock[0].delta  # each task its own draw


def test_the_plan_runs_groups_seed_by_seed_and_skips_what_is_done() -> None:
    jobs = protocol.plan(["open_door"], ["diff-transfer", "cem", "direct"], done=set(), n_targets=2, seeds=2)
    first = jobs[0]
    assert first.methods == ("diff-transfer", "cem") and first.seed == 0 and first.target.id == "t00"
    direct = [j for j in jobs if j.methods == ("direct",)]
    assert len(direct) == 3 and {j.seed for j in direct} == {0}  # deterministic: one seed
    assert len([j for j in jobs if "cem" in j.methods]) == 3 * 2
    done = {("open_door", "t00", "diff-transfer", 0), ("open_door", "t00", "cem", 0)}
    again = protocol.plan(["open_door"], ["diff-transfer", "cem", "direct"], done=done, n_targets=2, seeds=2)
    assert len(again) == len(jobs) - 1 and all(
        not (j.target.id == "t00" and j.seed == 0 and j.methods != ("direct",)) for j in again
    )


def test_the_plan_can_start_at_a_later_seed_for_a_second_machine() -> None:
    jobs = protocol.plan(["open_door"], ["diff-transfer", "direct"], done=set(), n_targets=2, seeds=4, first_seed=2)
    assert {j.seed for j in jobs} == {2, 3} and all(j.methods == ("diff-transfer",) for j in jobs)
    assert len(jobs) == 3 * 2
    for bad in (-1, 4):
        with pytest.raises(ValueError, match="first seed must be in 0 ... 3"):
            protocol.plan(["open_door"], ["cem"], done=set(), seeds=4, first_seed=bad)


def test_a_record_keeps_its_path_to_six_significant_digits() -> None:
    path = [
        {
            "hop": 0,
            "delta": [0.012, 0.041887902047863905],
            "iterations": 23,
            "loss": 20.973949238012274,
            "distance": 4.579732441749442e-05,
            "accepted": True,
        }
    ]
    assert protocol.compact_path(path) == [
        {
            "hop": 0,
            "delta": [0.012, 0.0418879],
            "iterations": 23,
            "loss": 20.9739,
            "distance": 4.57973e-05,
            "accepted": True,
        }
    ]


def test_read_runs_skips_a_torn_last_line(tmp_path: Path) -> None:
    path = tmp_path / "runs.jsonl"
    path.write_text(json.dumps({"task": "open_door"}) + '\n{"task": "open_do')
    assert protocol.read_runs(path) == [{"task": "open_door"}]
    assert protocol.read_runs(tmp_path / "missing.jsonl") == []


def test_the_commit_is_dirty_for_changed_code_not_for_rendered_results_or_docs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import subprocess

    def git(*args: str) -> None:
        subprocess.run(
            ["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t", *args],
            check=True,
            capture_output=True,
        )

    for name in ("code.py", "docs/tables.md", "results/runs.jsonl"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text("a\n")
    git("init", "-q")
    git("add", ".")
    git("commit", "-q", "-m", "first")
    monkeypatch.setattr(protocol, "REPO", tmp_path)
    clean = protocol.commit()
    assert len(clean) >= 7 and not clean.endswith("+dirty")
    (tmp_path / "docs/tables.md").write_text("rendered\n")
    (tmp_path / "results/runs.jsonl").write_text("a\nb\n")
    assert protocol.commit() == clean
    (tmp_path / "code.py").write_text("b\n")
    assert protocol.commit() == clean + "+dirty"


def test_a_job_records_its_run_judged_and_what_it_depends_on() -> None:
    target = protocol.Target("open_door", "t99", (0.03, -0.03, 0.0, 0.0, 0.0, 0.1745))
    (r,), errors = protocol.run_job(protocol.Job(target, ("cem",), 0), "abc1234")
    assert errors == []
    assert r["target"] == "t99" and r["method"] == "cem" and r["commit"] == "abc1234"
    assert r["success"] and r["distance"] <= get_task("open_door").success_threshold
    assert r["machine"]["backend"] == "cpu" and r["machine"]["cpus"] >= 1
    assert r["machine"]["cpu"] == cpu_model() and r["machine"]["cpu"] != "unknown"
    assert r["cost"]["forward_steps"] == r["cost"]["rollouts"] * get_task("open_door").steps
    assert "params" not in r and json.loads(json.dumps(r)) == r
    assert r["path"] and all(h["loss"] == float(f"{h['loss']:.6g}") for h in r["path"])


def test_every_method_of_the_protocol_is_registered() -> None:
    from ros_difftransfer.methods import method_names

    in_groups = [m for group in protocol.GROUPS for m in group]
    assert [m for m in in_groups if m not in method_names()] == []
    assert sorted(in_groups) == sorted(method_names())  # and every registered method is in the protocol


def test_landscapes_run_the_paper_method_to_each_hard_target_and_plot_its_bag(monkeypatch, tmp_path) -> None:

    calls = []

    class Result:
        success, iterations, bag = True, 3, tmp_path / "bag"

    def fake_run(task, delta, *, method, seed, out_dir):
        calls.append((task.name, tuple(delta), method, seed, out_dir))
        return Result()

    monkeypatch.setattr(protocol, "run_transfer", fake_run)
    monkeypatch.setattr(protocol, "plot_landscape", lambda bag, out: out)
    pngs = protocol.landscapes(["open_door"], tmp_path)
    task = protocol.get_task("open_door")
    assert calls == [("open_door", tuple(task.hard_target), "diff-transfer-paper", 0, tmp_path / "landscapes")]
    assert pngs == [tmp_path / "landscape_open_door.png"]


def test_a_method_that_cannot_run_is_reported_and_not_recorded(monkeypatch, tmp_path) -> None:

    def stale(task, delta, *, method, seed, write_bag, resume, checkpoint):
        raise ValueError("results/maml/open_door.pt was meta-trained on another version of the scene")

    monkeypatch.setattr(protocol, "warm", lambda task, methods=(): None)
    monkeypatch.setattr(protocol, "run_transfer", stale)
    target = protocol.Target("open_door", "t99", (0.03, -0.03, 0.0, 0.0, 0.0, 0.1745))
    records, errors = protocol.run_job(protocol.Job(target, ("maml",), 0), "abc1234")
    assert records == [] and len(errors) == 1
    assert errors[0].startswith("open_door t99 maml seed 0: ValueError:") and "another version" in errors[0]


def test_a_cut_run_goes_on_from_its_checkpoint_and_drops_it_once_recorded(monkeypatch, tmp_path) -> None:
    from ros_difftransfer.transfer.checkpoint import Checkpoint

    seen: list = []

    class Result:
        def to_json(self):
            return {"task": "open_door", "method": "linear", "seed": 0, "success": True, "resumed": 1}

    def cut_then_finish(task, delta, *, method, seed, write_bag, resume, checkpoint):
        seen.append(resume)
        if resume is None:  # the first call: one accepted sub-task, then the call is cut
            checkpoint(Checkpoint(np.full(6, 0.01), np.zeros((3, 2)), [np.zeros(6), np.full(6, 0.01)], [], wall_s=7.0))
            raise TimeoutError("the call's time ran out")
        return Result()

    monkeypatch.setattr(protocol, "warm", lambda task, methods=(): None)
    monkeypatch.setattr(protocol, "run_transfer", cut_then_finish)
    job = protocol.Job(protocol.Target("open_door", "t99", (0.03, -0.03, 0.0, 0.0, 0.0, 0.1745)), ("linear",), 0)
    kept = protocol.checkpoint_file(tmp_path, job, "linear", "abc1234")
    records, errors = protocol.run_job(job, "abc1234", tmp_path)
    assert records == [] and len(errors) == 1 and kept.exists()
    assert protocol.run_job(job, "other", tmp_path)[1] and seen[-1] is None  # another commit's code starts over
    kept.write_bytes(b"torn")
    protocol.run_job(job, "abc1234", tmp_path)
    assert seen[-1] is None  # a torn checkpoint is no progress: the run starts over (and keeps a new one)
    records, errors = protocol.run_job(job, "abc1234", tmp_path)
    assert errors == [] and len(records) == 1 and records[0]["resumed"] == 1
    assert seen[-1].wall_s == 7.0 and np.allclose(seen[-1].delta, 0.01)  # it went on from the checkpoint
    assert not kept.exists()


def _kitchen_record(target: str, *, benchmark_success: bool, touched: list[str] | None = None) -> dict:
    """A recorded knob run whose scene replay passes and whose benchmark verdict comes with
    every contact (or, when it passes, agrees), as a run recorded before `touched` and the true
    shapes' stage existed; with `touched`, as one recorded today."""
    stages = kitchen.CHAIN if touched is not None else [s for s in kitchen.CHAIN if s != "true shapes"]
    chain = {stage: {"success": True, "distance": 0.1} for stage in stages}
    chain["every contact"]["success"] = chain["benchmark"]["success"] = benchmark_success
    if touched is not None:
        for stage in chain.values():
            stage["touched"] = touched
    return {
        "task": "kitchen_knob",
        "target": target,
        "method": "diff-transfer",
        "seed": 0,
        "iterations": 4,
        "success": True,
        "benchmark_success": benchmark_success,
        "judge_chain": chain,
        "commit": "abc1234",
    }


def test_retrace_reruns_the_untraced_parting_runs_once_and_folds_in_what_reproduced(monkeypatch, tmp_path) -> None:
    runs = tmp_path / "paper_runs.jsonl"
    recorded = [
        _kitchen_record("t03", benchmark_success=False),
        _kitchen_record("t04", benchmark_success=True),
        _kitchen_record("t05", benchmark_success=False),
    ]
    runs.write_text("".join(json.dumps(r) + "\n" for r in recorded))
    ran: list[str] = []

    def rerun(job, revision):
        ran.append(job.target.id)
        same = job.target.id == "t03"  # t05's re-run ends otherwise: not folded in
        r = _kitchen_record(job.target.id, benchmark_success=not same, touched=["lightswitchroot"])
        return [r], []

    monkeypatch.setattr(traces_module, "run_job", rerun)
    assert traces_module.retrace(["kitchen_knob"], ["diff-transfer"], out=runs, echo=lambda _: None) == 2
    assert ran == ["t03", "t05"]
    traces = protocol.read_runs(tmp_path / "kitchen_traces.jsonl")
    assert [t["reproduced"] for t in traces] == [True, False]
    assert traces_module.retrace(["kitchen_knob"], ["diff-transfer"], out=runs, echo=lambda _: None) == 0
    merged = {r["target"]: r for r in protocol.with_traces(protocol.read_runs(runs), traces)}
    assert merged["t03"]["judge_chain"]["benchmark"]["touched"] == ["lightswitchroot"]
    assert "touched" not in merged["t05"]["judge_chain"]["benchmark"]
    assert merged["t04"] == recorded[1]
