"""bench scale's pieces that need no simulation: its targets, its tables, its command line."""

import numpy as np
import pytest

from ros_difftransfer import cli
from ros_difftransfer.experiments.scale_bench import JITTER, bench_targets
from ros_difftransfer.experiments.scale_page import markdown
from ros_difftransfer.tasks import get_task


def test_bench_targets_are_the_hard_target_and_jittered_copies_with_stable_prefixes() -> None:
    task = get_task("close_grill")
    targets = bench_targets(task, 16, seed=0)
    assert targets.shape == (16, 6)
    np.testing.assert_array_equal(targets[0], task.hard_target)
    low, high = task.bounds
    assert np.all(targets >= low) and np.all(targets <= high)
    assert np.all(np.abs(targets - np.asarray(task.hard_target)) <= JITTER + 1e-12)
    assert len({tuple(t) for t in targets}) == 16
    np.testing.assert_array_equal(bench_targets(task, 4, seed=0), targets[:4])  # every prefix is the same draw


def test_the_report_renders_every_row() -> None:
    report = {
        "task": "close_grill",
        "T": 150,
        "commit": "abc",
        "date": "today",
        "note": "shared",
        "wall_s": 10.0,
        "load_start": [1.0],
        "load_end": [2.0],
        "machine": {"backend": "cpu", "device": "cpu", "cpus": 2, "jax": "0.10.2"},
        "gradients": {
            "value_and_grad_ms": 278.0,
            "value_and_grad_cold_s": 40.0,
            "batches": [
                {"B": 1, "call_s": 0.278, "gradients_per_s": 3.6, "speedup_vs_one_at_a_time": 1.0, "compile_s": 39.7}
            ],
            "capped": "B stops at 256.",
        },
        "rollouts": {
            "rollout_ms": 12.0,
            "rollout_cold_s": 5.0,
            "batches": [
                {"R": 32, "call_s": 0.05, "rollouts_per_s": 640.0, "speedup_vs_one_at_a_time": 7.68, "compile_s": 3.1}
            ],
        },
        "transfer": {"cold_s": 90.0, "warm_s": 20.0, "iterations": 44},
        "targets": [
            {
                "targets": 16,
                "sequential_per_min": 3.0,
                "sequential_measured_on": 16,
                "sequential_success": "16/16",
                "lockstep": {
                    "per_min": 7.5,
                    "success": "16/16",
                    "ratio_to_sequential": 2.5,
                    "wall_s": 128.0,
                    "sim_s": 100.5,
                    "calls": 63,
                    "rollout_rows": 2048,
                    "padded_rows": 512,
                },
                "hops": {"per_min": 4.0, "ratio_to_sequential": 1.33},
            }
        ],
    }
    text = markdown(report)
    assert "| 16 | 3.0 (16) | 16/16 | 7.5 | 16/16 | 2.5 | 4.0 | 1.33 |" in text
    assert "| 1 | 0.278 | 3.6 | 1.0 | 39.7 |" in text and "B stops at 256." in text and "shared" in text
    assert "| T = 150 | 12.0 ms | 5.0 s |" in text and "| 32 | 0.05 | 640.0 | 7.68 | 3.1 |" in text
    assert "| 16 | 128.0 | 100.5 | 63 | 2048 (512) |" in text


def test_bench_scale_and_up_sims_reach_their_functions(monkeypatch, capsys) -> None:
    import ros_difftransfer.experiments.scale_bench as scale_bench
    import ros_difftransfer.nodes.supervisor as supervisor

    seen = {}
    monkeypatch.setattr(scale_bench, "bench_scale", lambda *a, **k: seen.__setitem__("bench", (a, k)))
    monkeypatch.setattr(supervisor, "up", lambda *a, **k: seen.setdefault("up", (a, k)) and 0)
    assert cli.main(["bench", "scale", "--with-256", "--max-batch", "16", "--budget", "300"]) == 0
    args, kwargs = seen["bench"]
    assert args == ("close_grill", [1, 16, 256]) and kwargs["batches"] == [1, 4, 16] and kwargs["budget"] == 300
    assert kwargs["method"] is None and kwargs["parts"] == scale_bench.PARTS
    assert cli.main(["bench", "scale", "--parts", "rollouts"]) == 0
    assert seen["bench"][1]["parts"] == ["rollouts"]
    assert cli.main(["bench", "scale", "--methods", "diff-transfer-paper"]) == 0
    assert seen["bench"][1]["method"] == "diff-transfer-paper"
    assert cli.main(["bench", "scale", "--methods", "direct", "linear"]) == 2
    assert "bench scale measures one method at a time" in capsys.readouterr().err
    assert cli.main(["up", "--sims", "3"]) == 0
    assert seen["up"][1]["sims"] == 3
    assert cli.main(["up", "--sims", "0"]) == 2


def test_a_run_of_some_parts_keeps_the_files_other_parts(monkeypatch, tmp_path) -> None:
    import json

    import ros_difftransfer.experiments.scale_bench as scale_bench

    info = {"backend": "cpu", "device": "cpu", "cpus": 2, "jax": "0.10.2"}
    monkeypatch.setattr(scale_bench, "machine", lambda: info)
    monkeypatch.setattr(scale_bench, "commit", lambda: "abc")
    grads = {"value_and_grad_ms": 1.0, "value_and_grad_cold_s": 2.0, "batches": []}
    monkeypatch.setattr(scale_bench, "gradient_rows", lambda *a: grads)
    monkeypatch.setattr(
        scale_bench, "whole_transfer", lambda task, method: {"cold_s": 9.0, "warm_s": 3.0, "iterations": 7}
    )
    monkeypatch.setattr(
        scale_bench, "rollout_rows", lambda *a: {"rollout_ms": 1.0, "rollout_cold_s": 2.0, "batches": []}
    )
    scale_bench.bench_scale("close_grill", parts=["rollouts", "gradients"], out_dir=tmp_path)
    monkeypatch.setattr(scale_bench, "gradient_rows", lambda *a: pytest.fail("gradients measured again"))
    report = scale_bench.bench_scale("close_grill", parts=["transfer"], out_dir=tmp_path)
    saved = json.loads((tmp_path / "scale_cpu.json").read_text())
    assert saved["rollouts"]["rollout_ms"] == 1.0
    assert (
        saved["gradients"] == grads and saved["transfer"]["warm_s"] == 3.0 and saved == json.loads(json.dumps(report))
    )
    assert "| close_grill | 9.0 s | 3.0 s | 7 |" in (tmp_path / "scale_cpu.md").read_text()
    other = scale_bench.bench_scale("close_grill", parts=["transfer"], out_dir=tmp_path, method="direct")
    assert other["method"] == "direct" and "gradients" not in other
    assert "method direct" in (tmp_path / "scale_cpu_direct.md").read_text()

    def rows_of(task, counts, *a, on_row, **k):
        on_row(
            [
                {"targets": n, "sequential_per_min": float(n), "sequential_measured_on": 1, "sequential_success": "1/1"}
                for n in counts
            ]
        )

    monkeypatch.setattr(scale_bench, "targets_rows", rows_of)
    scale_bench.bench_scale("close_grill", [1, 16], parts=["targets"], out_dir=tmp_path)
    merged = scale_bench.bench_scale("close_grill", [256, 16], parts=["targets"], out_dir=tmp_path)
    assert [r["targets"] for r in merged["targets"]] == [1, 16, 256] and merged["transfer"]["warm_s"] == 3.0
    with pytest.raises(ValueError, match="parts must be some of"):
        scale_bench.bench_scale("close_grill", parts=["speed"], out_dir=tmp_path)


def test_the_sequential_sample_spreads_over_the_targets_from_first_to_last() -> None:
    from ros_difftransfer.experiments.scale_bench import sample_indices

    assert sample_indices(256, 4) == [0, 85, 170, 255]
    assert sample_indices(16, 16) == list(range(16)) and sample_indices(3, 16) == [0, 1, 2]
    picked = sample_indices(256, 16)
    assert len(picked) == 16 and picked[0] == 0 and picked[-1] == 255
    assert max(np.diff(picked)) - min(np.diff(picked)) <= 1
