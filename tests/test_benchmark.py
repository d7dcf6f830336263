"""bench via-ros's page: every target's row says what each judge found, failures as plainly as passes."""

from ros_difftransfer.benchmark import via_ros_markdown


def _row(target: str, success: bool | None, bench: bool | None, error: str | None = None) -> dict:
    return {"task": "kitchen_knob", "target": target, "request_s": 90.0, "error": error, "delta_target": [0.0] * 6,
            "success": success, "distance": 4.2, "distance_unit": "deg", "iterations": 3, "wall_s": 80.0,
            "benchmark_success": bench, "benchmark_distance": 0.41, "bag": "bags/results/x"}


def test_the_via_ros_page_names_each_judges_verdict_and_every_target_not_run() -> None:
    rows = [dict(_row("default", True, True), in_process={"success": True, "benchmark_success": False, "iterations": 5}),
            _row("random 0 (seed 1)", True, False), _row("random 1 (seed 1)", None, None, "planner busy")]
    info = {"machine": {"host": "vm", "cpus": 2, "backend": "cpu", "jax": "0.4"}, "commit": "abc", "load_average": [2.0] * 3,
            "rows": rows}
    lines = via_ros_markdown(info).splitlines()
    default, random0, random1 = (next(line for line in lines if f"| {r['target']} |" in line) for r in rows)
    assert "| pass (4.2 deg) | pass (0.41) | 3 | 80.0 | pass / FAIL, 5 |" in default
    assert "| pass (4.2 deg) | FAIL (0.41) |" in random0 and random0.endswith("| – |")
    assert "not run: planner busy" in random1
    assert "vm (2 cores, cpu" in lines[0] and "commit abc" in lines[0]
