"""bench via-ros's page: every target's row says what each judge found, failures as plainly as passes;
bench core's page: the fresh-process table, a failed transfer said so."""

from ros_difftransfer.experiments.benchmark import core_markdown
from ros_difftransfer.experiments.nodes_bench import via_ros_markdown


def _row(target: str, success: bool | None, bench: bool | None, error: str | None = None) -> dict:
    return {
        "task": "kitchen_knob",
        "target": target,
        "request_s": 90.0,
        "error": error,
        "delta_target": [0.0] * 6,
        "success": success,
        "distance": 4.2,
        "distance_unit": "deg",
        "iterations": 3,
        "wall_s": 80.0,
        "benchmark_success": bench,
        "benchmark_distance": 0.41,
        "bag": "bags/results/x",
    }


def test_the_via_ros_page_names_each_judges_verdict_and_every_target_not_run() -> None:
    rows = [
        dict(_row("default", True, True), in_process={"success": True, "benchmark_success": False, "iterations": 5}),
        _row("random 0 (seed 1)", True, False),
        _row("random 1 (seed 1)", None, None, "planner busy"),
    ]
    info = {
        "machine": {"host": "vm", "cpus": 2, "backend": "cpu", "jax": "0.4"},
        "commit": "abc",
        "load_average": [2.0] * 3,
        "rows": rows,
    }
    lines = via_ros_markdown(info).splitlines()
    default, random0, random1 = (next(line for line in lines if f"| {r['target']} |" in line) for r in rows)
    assert "| pass (4.2 deg) | pass (0.41) | 3 | 80.0 | pass / FAIL, 5 |" in default
    assert "| pass (4.2 deg) | FAIL (0.41) |" in random0 and random0.endswith("| – |")
    assert "not run: planner busy" in random1
    assert "vm (2 cores, cpu" in lines[0] and "commit abc" in lines[0]


def test_the_core_page_shows_each_fresh_process_figure_and_a_failed_transfer() -> None:
    core = {
        "compile_forward_s": 1.0,
        "compile_grad_s": 2.0,
        "compile_vmap_grad_s": 3.0,
        "ms_per_rollout": 4.0,
        "ms_per_rollout_in_batch_64": 0.5,
        "ms_per_value_and_grad": 50.0,
        "value_and_grad_over_rollout": 12.5,
        "value_and_grad_over_batched_rollout": 100.0,
        "vmap8_speedup": 3.0,
        "transfer_step_s": 0.3,
        "transfer_step_iterations": 1,
    }
    fresh = {
        "import_s": 3.04,
        "first_rollout_s": 1.01,
        "warm_rollout_s": 0.008,
        "first_value_and_grad_s": 5.36,
        "warm_value_and_grad_s": 0.171,
        "first_rollout_batch_32_s": 0.99,
        "warm_rollout_batch_32_s": 0.081,
        "first_transfer_s": 8.4,
        "warm_transfer_s": 0.78,
        "first_over_warm": 10.8,
        "transfer_process_s": 12.6,
        "iterations": 6,
        "success": True,
    }
    rows = [
        {**core, "task": "open_drawer", "fresh_process": fresh},
        {**core, "task": "open_door", "fresh_process": {**fresh, "success": False}},
        {**core, "task": "change_clock"},
    ]
    info = {
        "machine": {"host": "vm", "cpus": 2, "backend": "cpu", "jax": "0.4"},
        "commit": "abc",
        "load_average": [2.0] * 3,
        "rows": rows,
    }
    lines = core_markdown(info).splitlines()
    assert any("rollout batch 32" in line for line in lines)
    drawer = [line for line in lines if line.startswith("| open_drawer |")]
    door = [line for line in lines if line.startswith("| open_door |")]
    assert len(drawer) == 2 and len(door) == 2 and len([x for x in lines if x.startswith("| change_clock |")]) == 1
    assert drawer[1] == (
        "| open_drawer | 1.01 / 0.008 s | 5.36 / 0.171 s | 0.99 / 0.081 s | 3.0 | 8.4 | 0.78 | 10.8× | 12.6 | 6 |"
    )
    assert door[1].endswith("| 6 (failed) |")
