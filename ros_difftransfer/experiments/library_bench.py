"""``difftransfer bench library``: what the library of solved transfers buys a stream of requests.

Per task, a stream of `n` seeded random targets over the task's bounds (`tasks.random_targets`,
seed `STREAM_SEED`) runs one after another in this process with one method, each run judged by
the C-engine replay, under three conditions:

- ``none``: every run starts from the task's source demonstration (no library);
- ``cold``: a library that starts empty and gains every success of the stream as it goes;
- ``warm``: a library first filled by an earlier stream of `n` other targets (seed
  `WARM_SEED`; its figures are the ``fill`` row), then the same stream.

Success, mean N, mean wall per target and how many runs started from an entry, with the
ratios of ``none`` to the others. The simulator is compiled before the first timed run. Written
to ``results/library_<backend>.json`` and ``.md`` after every condition, so a run cut short
keeps what it measured, and a run of some tasks keeps the file's other tasks. Figures only:
nothing here passes or fails on a clock.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from collections.abc import Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from ros_difftransfer.experiments.protocol import commit, warm
from ros_difftransfer.experiments.records import RESULTS
from ros_difftransfer.methods import DEFAULT_METHOD, get_method
from ros_difftransfer.sim.machine import machine
from ros_difftransfer.tasks import Task, get_task, random_targets
from ros_difftransfer.transfer.run import run_transfer

STREAM_SEED = 23
WARM_SEED = 2301
N_TARGETS = 100
CONDITIONS = ("none", "cold", "fill", "warm")


def log(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def run_stream(task: Task, targets: np.ndarray, method: str, library: Path | None, label: str) -> dict[str, Any]:
    """Run `targets` one after another (library file or none); the stream's figures and its runs."""

    runs = []
    for i, target in enumerate(targets):
        r = run_transfer(task, target, method=method, seed=0, write_bag=False, library=library)
        start = r.library.get("start", "source") if r.library else "source"
        runs.append(
            {
                "i": i,
                "success": bool(r.success),
                "N": int(r.iterations),
                "wall_s": round(r.wall_s, 3),
                "d": float(r.distance),
                "start": "source" if start == "source" else "entry",
                "start_distance": r.library.get("start_distance") if r.library else None,
                "source_distance": r.library.get("source_distance") if r.library else None,
            }
        )
        if (i + 1) % 10 == 0 or i + 1 == len(targets):
            log(
                f"bench library: {task} {label}: {i + 1}/{len(targets)}, "
                f"{sum(x['success'] for x in runs)} reached, mean N {np.mean([x['N'] for x in runs]):.1f}"
            )
    return summary(runs)


def summary(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """A stream's success, mean N and wall, and the runs that started from a library entry."""
    return {
        "targets": len(runs),
        "successes": sum(r["success"] for r in runs),
        "mean_N": round(float(np.mean([r["N"] for r in runs])), 2),
        "mean_wall_s": round(float(np.mean([r["wall_s"] for r in runs])), 3),
        "from_entry": sum(r["start"] == "entry" for r in runs),
        "runs": runs,
    }


def bench_task(task_name: str, n: int, method: str, on_part: Any = None) -> dict[str, Any]:
    """The four streams of one task (``none``, ``cold``, ``fill``, ``warm``); `on_part(row)` after each."""

    task = get_task(task_name)
    stream = random_targets(task, n, STREAM_SEED)
    earlier = random_targets(task, n, WARM_SEED)
    t0 = time.perf_counter()
    warm(task)
    row: dict[str, Any] = {"task": task.name, "targets": n, "compile_s": round(time.perf_counter() - t0, 1)}
    with tempfile.TemporaryDirectory(prefix="difftransfer_library_bench_") as tmp:
        cold, filled = Path(tmp) / "cold.sqlite3", Path(tmp) / "warm.sqlite3"
        for label, targets, library in (
            ("none", stream, None),
            ("cold", stream, cold),
            ("fill", earlier, filled),
            ("warm", stream, filled),
        ):
            row[label] = run_stream(task, targets, method, library, label)
            if on_part is not None:
                on_part(row)
    return row


def ratios(row: dict[str, Any]) -> dict[str, dict[str, float | None]]:
    """``none``'s mean N and wall over each library condition's (how many times lower)."""
    base = row["none"]
    out = {}
    for label in ("cold", "warm"):
        if label in row:
            c = row[label]
            out[label] = {
                "N": round(base["mean_N"] / c["mean_N"], 2) if c["mean_N"] else None,
                "wall": round(base["mean_wall_s"] / c["mean_wall_s"], 2) if c["mean_wall_s"] else None,
            }
    return out


def markdown(report: dict[str, Any]) -> str:
    """The report as one markdown table (the tasks it holds)."""
    m = report["machine"]
    lines = [
        f"# bench library: {report['method']}, {m['backend']} ({m['device']}), {m['cpus']} cores",
        "",
        f"Per task a stream of {report['targets']} random targets over the task's bounds (seed {STREAM_SEED}), "
        "run one after another and judged by the C-engine replay: with no library (none), with a library that "
        "starts empty and gains each success (cold), and with a library first filled by "
        f"{report['targets']} other random targets (seed {WARM_SEED}, the fill row), then the same stream "
        "(warm). × is none's mean over the row's: how many times lower.",
        "",
        f"Commit {report['commit']}, {report['date']}, jax {m['jax']}, load average at start "
        f"{report['load_start']}, at end {report['load_end']}; {report['wall_s']:.0f} s in all.",
        "",
        "| task | stream | success | mean N | mean wall s | started from an entry | × N | × wall |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in report["tasks"]:
        rat = ratios(row) if "none" in row else {}
        for label in CONDITIONS:
            if label not in row:
                continue
            s = row[label]
            x = rat.get(label, {})
            lines.append(
                f"| {row['task']} | {label} | {s['successes']}/{s['targets']} | {s['mean_N']} | "
                f"{s['mean_wall_s']} | {s['from_entry']} | {x.get('N') or ''} | {x.get('wall') or ''} |"
            )
    return "\n".join(lines) + "\n"


def bench_library(
    tasks: Sequence[str], n: int = N_TARGETS, *, method: str | None = None, out_dir: Path | None = None
) -> dict[str, Any]:
    """Run every task's streams on this process's JAX device; write results/library_<backend>.*."""

    if n < 1:
        raise ValueError(f"bench library needs at least one target per stream, got {n}")
    method = get_method(method or DEFAULT_METHOD).name
    names = [get_task(t).name for t in tasks]
    t0 = time.perf_counter()
    info = machine()
    out = Path(out_dir or RESULTS)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"library_{info['backend']}"
    kept: list[dict[str, Any]] = []
    if stem.with_suffix(".json").is_file():
        earlier = json.loads(stem.with_suffix(".json").read_text())
        if (earlier.get("method"), earlier.get("targets"), earlier.get("machine", {}).get("device")) == (
            method,
            n,
            info["device"],
        ):
            kept = [r for r in earlier.get("tasks", []) if r["task"] not in names]
    report: dict[str, Any] = {
        "method": method,
        "targets": n,
        "machine": info,
        "commit": commit(),
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "load_start": [round(v, 2) for v in os.getloadavg()],
        "tasks": list(kept),
    }

    def save(row: dict[str, Any]) -> None:
        report["tasks"] = [r for r in report["tasks"] if r["task"] != row["task"]] + [row]
        report["load_end"] = [round(v, 2) for v in os.getloadavg()]
        report["wall_s"] = time.perf_counter() - t0
        stem.with_suffix(".json").write_text(json.dumps(report, indent=1) + "\n")
        stem.with_suffix(".md").write_text(markdown(report))

    for name in names:
        bench_task(name, n, method, on_part=save)
    print(markdown(report))
    log(f"bench library: wrote {stem}.json and {stem}.md")
    return report
