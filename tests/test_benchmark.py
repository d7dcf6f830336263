"""The methods benchmark's bookkeeping: resume from a JSON-lines file, and the table it prints."""

import json
from pathlib import Path

from ros_difftransfer import benchmark


def _run(task: str, method: str, seed: int, success: bool, n: int, d: float) -> dict:
    return {"task": task, "method": method, "seed": seed, "success": success, "iterations": n,
            "distance": d, "distance_unit": "deg", "wall_s": 1.0}


def test_bench_methods_keeps_finished_runs_and_runs_nothing_twice(tmp_path: Path, monkeypatch) -> None:
    out = tmp_path / "runs.jsonl"
    runs = [_run("open_door", "direct", s, False, 1, 30.0) for s in range(2)]
    out.write_text("".join(json.dumps(r) + "\n" for r in runs) + '{"task": "open_do')  # torn last line

    def fail(job):
        raise AssertionError(f"{job} was already in the file")

    monkeypatch.setattr(benchmark, "_one_run", fail)
    results = benchmark.bench_methods(["open_door"], 2, ("direct",), 1, out)
    assert sorted(r["seed"] for r in results) == [0, 1]


def test_read_runs_skips_a_torn_line(tmp_path: Path) -> None:
    path = tmp_path / "runs.jsonl"
    path.write_text(json.dumps(_run("open_door", "linear", 0, True, 3, 1.0)) + "\n{\"task\"")
    assert [r["method"] for r in benchmark.read_runs(path)] == ["linear"]


def test_format_table_reports_success_rate_and_means_per_task_and_method() -> None:
    rows = [_run("open_door", "diff-transfer", 0, True, 10, 1.0), _run("open_door", "diff-transfer", 1, False, 30, 3.0),
            _run("open_door", "direct", 0, False, 1, 30.0)]
    table = benchmark.format_table(rows).splitlines()
    dt = next(line for line in table if "diff-transfer" in line)
    assert "1/2" in dt and "20.0±10.0" in dt and "57.8" in dt  # the paper's N̄ beside ours
    direct = next(line for line in table if " direct " in line)
    assert "0/1" in direct and "57.8" not in direct
