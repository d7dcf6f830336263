"""The one run result: counts from its hops, its summary record, and the JSON made from that summary."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ros_difftransfer.bags import ActionRecord, read_hops, read_summary, write_result_bag
from ros_difftransfer.search.result import HopLog, RunResult, run_json

TARGET = np.array([0.06, -0.05, 0.0, 0.0, 0.0, 0.3])
CONFIG = {"budget": 60, "eps_t": 2.25, "hidden": [64, 64], "lr_finetune": 1e-3, "target_first": True}


def judged() -> RunResult:
    """A run of two attempts (one rejected), judged as run_transfer judges it."""
    hops = [
        HopLog(hop_index=0, delta=TARGET, iterations=15, loss=9.0, distance=3.0, accepted=False, q_value=-1.5, depth=1),
        HopLog(
            hop_index=1, delta=TARGET / 2, iterations=4, loss=0.25, distance=0.5, accepted=True, q_value=-0.5, depth=1
        ),
    ]
    result = RunResult.of_hops(
        method="diff-transfer",
        seed=7,
        delta_target=TARGET,
        success=False,
        reason="budget exhausted",
        actions=np.zeros((3, 7)),
        path=[np.zeros(6), TARGET / 2],
        hops=hops,
        rollouts=21,
        wall_s=0.0,
        config=CONFIG,
    )
    result.task, result.distance, result.distance_mjx, result.distance_unit = "close_grill", 7.25, 7.5, "deg"
    result.wall_s = 12.3456
    return result


def test_counts_come_from_the_hops_and_the_final_delta_from_the_path() -> None:
    r = judged()
    assert (r.iterations, r.subtasks, r.rejected, r.rollouts) == (19, 1, 1, 21)
    assert np.array_equal(r.final_delta, TARGET / 2)


def test_the_summary_holds_every_field_of_the_json() -> None:
    r = judged()
    s = r.summary()
    assert (s.task, s.method, s.seed, s.success, s.reason) == (
        "close_grill",
        "diff-transfer",
        7,
        False,
        "budget exhausted",
    )
    assert (s.iterations, s.subtasks, s.rejected, s.rollouts) == (19, 1, 1, 21)
    assert (s.distance, s.distance_mjx, s.distance_unit, s.wall_s) == (7.25, 7.5, "deg", 12.3456)
    out = r.to_json()
    assert out == run_json(s, r.hops, None)
    assert out["params"] == CONFIG and out["wall_s"] == 12.346 and out["bag"] is None
    assert [h["hop"] for h in out["path"]] == [0, 1] and out["path"][1]["delta"] == list(TARGET / 2)
    assert set(out) == {
        "task",
        "method",
        "seed",
        "delta_target",
        "success",
        "iterations",
        "subtasks",
        "rejected",
        "rollouts",
        "distance",
        "distance_mjx",
        "distance_unit",
        "wall_s",
        "reason",
        "bag",
        "path",
        "params",
        "cost",
        "iterations_offline",
        "resumed",
        "benchmark",
        "benchmark_success",
        "benchmark_distance",
        "limits",
        "start",
        "library",
    }
    assert out["start"] == {"from": "source"} and out["library"] is None  # a run without a library
    assert out["limits"] is None  # judged here without a limit report
    assert (out["benchmark"], out["benchmark_success"], out["benchmark_distance"]) == (None, None, None)  # no judge


def test_a_benchmark_verdict_goes_into_the_summary_and_the_json() -> None:
    import dataclasses

    r = dataclasses.replace(judged(), benchmark="microwave", benchmark_success=True, benchmark_distance=0.125)
    s = r.summary()
    assert (s.benchmark, s.benchmark_success, s.benchmark_distance) == ("microwave", True, 0.125)
    out = r.to_json()
    assert (out["benchmark"], out["benchmark_success"], out["benchmark_distance"]) == ("microwave", True, 0.125)


def test_the_json_of_a_result_bag_is_the_runs(tmp_path: Path) -> None:
    r = judged()
    actions = ActionRecord(
        task=r.task,
        scene_file="close_grill.xml",
        scene_sha256="0" * 64,
        delta=TARGET,
        control_dt=0.01,
        joint_names=[f"j{i}" for i in range(7)],
        actuator_targets=r.actions,
        initial_qpos=np.zeros(7),
        initial_qvel=np.zeros(7),
    )
    r.bag = write_result_bag(tmp_path / "run", actions=actions, hops=r.hops, summary=r.summary(), method=r.method)
    assert run_json(read_summary(r.bag), read_hops(r.bag), r.bag) == r.to_json()
    unjudged = RunResult.of_hops(
        method="linear-interpolation",
        seed=0,
        delta_target=TARGET,
        success=True,
        reason="reached target",
        actions=r.actions,
        path=[TARGET],
        hops=[],
        rollouts=0,
        wall_s=0.0,
        config={},
    )
    assert math.isnan(unjudged.summary().distance) and unjudged.to_json()["params"] == {}


def test_the_result_imports_neither_ros_nor_jax_nor_torch() -> None:
    """A client of the nodes makes the JSON from the planner's answer without loading the solvers."""
    import subprocess
    import sys

    code = (
        "import sys, ros_difftransfer.search.result; "
        "print(sorted(m for m in ('jax', 'rclpy', 'torch', 'mujoco') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stdout + out.stderr
