"""``difftransfer bench scale``: what batching buys, on this machine's JAX device, in one run.

Rows: one value_and_grad's latency (cold: its compile; warm: the best of five); the throughput
of vmapped value_and_grad batches of B = 1, 4, 16, ... (a compile per B, reported); one whole
Diff-Transfer run to the task's hard target in a fresh process with the compilation cache off
(cold) and again in that process (warm); and targets per minute for 1, 16 (and 256) targets,
sequential (``run_transfer`` one after another) against batched (``run_transfer_many``), each
run judged by the C-engine replay and recorded as a bag, as the CLI does.

The targets are the hard target and jittered copies of it (±2 cm in x and y, ±6° in yaw, from a
seed): random targets over the whole task space are mostly reached in one or two iterations,
which measures Python overhead rather than simulation. Sequential runs of many targets take
long (a GPU run is latency-bound: about 24 s each), so the sequential rate of n targets is
measured on its first `sequential_sample` targets and says so. One untimed run to the first
target warms the sequential path, and the batched run's shapes are compiled before it is timed
(the compile is reported beside it), so neither rate counts a compile.

Everything is written to ``results/scale_<backend>.json`` and ``.md``. Figures only: nothing
here passes or fails on a clock.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import jax
import numpy as np

from ros_difftransfer.engine.demos import load_source
from ros_difftransfer.experiments.protocol import commit
from ros_difftransfer.experiments.records import RESULTS
from ros_difftransfer.experiments.scale_page import markdown, write_page
from ros_difftransfer.methods import DEFAULT_METHOD, get_method
from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.sim.machine import machine
from ros_difftransfer.sim.simulator import get_simulator
from ros_difftransfer.tasks import DEG, Task, get_task
from ros_difftransfer.transfer.coordinator import lockstep_shapes
from ros_difftransfer.transfer.many import run_transfer_many
from ros_difftransfer.transfer.run import run_transfer

JITTER = np.array([0.02, 0.02, 0.0, 0.0, 0.0, 6 * DEG])
ROLLOUT_ROWS_CPU = (32, 256, 1024)  # rows of the batched rollout sweep: one probe batch up to 32 targets of them
ROLLOUT_ROWS_GPU = (32, 256, 1024, 8192)  # 8192: 256 targets of 32 rows, a full lockstep call


def log(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def bench_targets(task: Task, n: int, seed: int = 0) -> np.ndarray:
    """The hard target, then n - 1 copies of it jittered uniformly by ±JITTER, inside the bounds.

    Every prefix is the same draw: the first k targets of n are the targets of k."""
    low, high = task.bounds
    hard = np.asarray(task.hard_target, float)
    rng = np.random.default_rng([seed, 7])
    out = [hard]
    for _ in range(n - 1):
        out.append(np.clip(hard + rng.uniform(-1, 1, 6) * JITTER, low, high))
    return np.array(out[:n])


def sample_indices(n: int, k: int) -> list[int]:
    """k of n targets' indices spread evenly from the first to the last: the sequential runs a
    count's rate is measured on. The first targets alone are not a fair sample: the hard target's
    nearest jitters end in a few iterations, and later ones need path searches (Close Grill's first
    4 of 32: mean N 3.8, all 32: 17)."""
    return sorted({int(round(x)) for x in np.linspace(0, n - 1, k)}) if k < n else list(range(n))


def _timed(fn: Any, *args: Any, **kwargs: Any) -> tuple[float, Any]:
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return time.perf_counter() - t0, out


def _sweep(
    task: Task, sizes: Sequence[int], max_call_s: float, call: str, key: str, unit: str
) -> tuple[float, float, list[dict[str, Any]]]:
    """The simulator's `call` alone (warm and cold seconds) and its batched twin ``<call>_batch``
    over the source actions at each size (rows named by `key`, throughput in `unit`/s), stopping
    after a size whose call took longer than `max_call_s`."""

    sim = get_simulator(task)
    one, batched = getattr(sim, call), getattr(sim, f"{call}_batch")
    a = load_source(task).actuator_targets
    hard = np.asarray(task.hard_target, float)
    cold, _ = _timed(one, a, np.zeros(6))
    warm = min(_timed(one, a, np.zeros(6))[0] for _ in range(5))
    log(f"bench scale: {call} {1000 * warm:.0f} ms warm, {cold:.1f} s cold (compile, or the cache's load)")
    rows = []
    for b in sizes:
        deltas = np.zeros((b, 6))
        deltas[:, 0] = np.linspace(0.0, hard[0], b)
        actions = np.repeat(a[None], b, axis=0)
        if b == 1:
            first, t = cold, warm
        else:
            first, _ = _timed(batched, actions, deltas)
            t = min(_timed(batched, actions, deltas)[0] for _ in range(2))
        rows.append(
            {
                key: b,
                "compile_s": round(first - t, 1),
                "call_s": round(t, 4),
                f"{unit}_per_s": round(b / t, 1),
                "speedup_vs_one_at_a_time": round(b * warm / t, 2),
            }
        )
        log(f"bench scale: {key} = {b}: {t:.3f} s a call, {b / t:.1f} {unit}/s ({b * warm / t:.1f}x one at a time)")
        if t > max_call_s:
            log(f"bench scale: stopping the {call} sweep: {key} = {b} took {t:.0f} s a call (> {max_call_s:g} s)")
            break
    return warm, cold, rows


def gradient_rows(task: Task, batches: Sequence[int], max_call_s: float) -> dict[str, Any]:
    """One value_and_grad's latency, and the throughput of vmapped batches of each B."""
    warm, cold, rows = _sweep(task, batches, max_call_s, "value_and_grad", "B", "gradients")
    return {"value_and_grad_ms": round(1000 * warm, 1), "value_and_grad_cold_s": round(cold, 1), "batches": rows}


def rollout_rows(task: Task, sizes: Sequence[int], max_call_s: float) -> dict[str, Any]:
    """One rollout's latency, and the throughput of batched rollouts of each R rows: the call the
    sampling steps (and a lockstep of many targets) make."""
    warm, cold, rows = _sweep(task, sizes, max_call_s, "rollout", "R", "rollouts")
    return {"rollout_ms": round(1000 * warm, 1), "rollout_cold_s": round(cold, 1), "batches": rows}


def whole_transfer(task: Task, method: str | None = None) -> dict[str, Any]:
    """One run of `method` (None: the default) to the hard target in a fresh process with the
    compilation cache off: cold, then warm."""
    code = (
        "import json, time, sys\n"
        "t0 = time.perf_counter()\n"
        "from ros_difftransfer.transfer.run import run_transfer\n"
        "from ros_difftransfer.tasks import get_task\n"
        f"task = get_task({task.name!r})\n"
        "imported = time.perf_counter() - t0\n"
        "out = []\n"
        "for _ in range(2):\n"
        "    t = time.perf_counter()\n"
        f"    r = run_transfer(task, task.hard_target, method={method!r}, seed=0, write_bag=False)\n"
        "    out.append({'wall_s': time.perf_counter() - t, 'iterations': r.iterations, 'success': r.success})\n"
        "print(json.dumps({'import_s': imported, 'runs': out}))\n"
    )
    env = {**os.environ, "DIFFTRANSFER_JAX_CACHE": "0"}
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=3600)
    if proc.returncode != 0:
        raise RuntimeError(f"the cold transfer's process failed: {proc.stderr.strip().splitlines()[-1:]}")
    data = json.loads(proc.stdout.strip().splitlines()[-1])
    cold, warm = data["runs"]
    row = {
        "process_s": round(time.perf_counter() - t0, 1),
        "import_s": round(data["import_s"], 1),
        "cold_s": round(cold["wall_s"], 1),
        "warm_s": round(warm["wall_s"], 1),
        "iterations": warm["iterations"],
        "success": warm["success"],
    }
    log(
        f"bench scale: one transfer to the hard target: {row['cold_s']} s cold (compile, cache off), "
        f"{row['warm_s']} s warm, N = {row['iterations']}"
    )
    return row


def precompile(task: Task, shapes: Any) -> float:
    """Compile every batch size of `shapes` (coordinator.lockstep_shapes: what the timed run will call),
    so no compile falls inside its wall time; seconds."""

    sim = get_simulator(task)
    a = load_source(task).actuator_targets
    t0 = time.perf_counter()
    sim.rollout(a, np.zeros(6))
    sim.value_and_grad(a, np.zeros(6))
    for b in shapes.sizes():
        if b > 1:
            sim.value_and_grad_batch(np.repeat(a[None], b, 0), np.zeros((b, 6)))
    for b in shapes.rollout_sizes():
        sim.rollout_batch(np.repeat(a[None], b, 0), np.zeros((b, 6)))
    return time.perf_counter() - t0


def targets_rows(
    task: Task,
    counts: Sequence[int],
    sequential_sample: int,
    budget: int | None,
    schedules: Sequence[str],
    seed: int = 0,
    method: str | None = None,
    on_row: Any = None,
) -> list[dict[str, Any]]:
    """Targets per minute of `method` (None: the default), sequential against batched, for each
    count of targets; `on_row(rows)` after each count (the rows so far)."""

    config = PathSearchConfig(**({"budget": budget} if budget else {}))
    sequential: dict[int, tuple[float, Any]] = {}  # index -> (wall, result), shared by every count
    rows = []
    with tempfile.TemporaryDirectory(prefix="difftransfer_scale_") as tmp:
        for n in counts:
            targets = bench_targets(task, n, seed)
            sample = min(n, sequential_sample)
            if not sequential:  # a process's first run pays its compiles (or cache loads): warm up, untimed
                t, _ = _timed(run_transfer, task, targets[0], method=method, seed=seed, config=config, write_bag=False)
                log(f"bench scale: warm-up run (not timed): {t:.1f} s")
            picked = sample_indices(n, sample)
            for i in picked:
                if i in sequential:
                    continue
                t, r = _timed(
                    run_transfer, task, targets[i], method=method, seed=seed, config=config, out_dir=Path(tmp) / "seq"
                )
                sequential[i] = (t, r)
                log(f"bench scale: sequential run of target {i}: {t:.1f} s, N = {r.iterations}, success {r.success}")
            seq = [sequential[i] for i in picked]
            seq_s = sum(t for t, _ in seq)
            row: dict[str, Any] = {
                "targets": n,
                "sequential_measured_on": sample,
                "sequential_s": round(seq_s, 1),
                "sequential_per_min": round(60 * sample / seq_s, 2),
                "sequential_success": f"{sum(r.success for _, r in seq)}/{sample}",
                "sequential_mean_N": round(float(np.mean([r.iterations for _, r in seq])), 1),
            }
            for schedule in schedules if n > 1 else ("lockstep",):
                if schedule != "lockstep" and n > 16:
                    continue
                compile_s = precompile(task, lockstep_shapes(config, n, method))
                wall, many = _timed(
                    run_transfer_many,
                    task,
                    targets,
                    method=method,
                    seed=seed,
                    config=config,
                    schedule=schedule,
                    out_dir=Path(tmp) / schedule,
                )
                rate = 60 * n / wall
                row[schedule] = {
                    "wall_s": round(wall, 1),
                    "per_min": round(rate, 2),
                    "success": f"{many.successes}/{n}",
                    "calls": many.calls,
                    "mean_N": round(
                        float(
                            np.mean([o.result.iterations for o in many.outcomes if o.result is not None] or [np.nan])
                        ),
                        1,
                    ),
                    "compile_s": round(compile_s, 1),
                    "sim_s": round(float(many.stats.get("sim_s", 0.0)), 1),
                    "rollout_rows": int(many.stats.get("rollout_rows", 0)),
                    "padded_rows": int(many.stats.get("padded_rows", 0)),
                    "ratio_to_sequential": round(rate / row["sequential_per_min"], 2),
                }
                log(
                    f"bench scale: {n} targets batched ({schedule}): {wall:.1f} s, {rate:.2f} targets/min, "
                    f"{many.successes}/{n} reached, {rate / row['sequential_per_min']:.2f}x sequential"
                )
            rows.append(row)
            if on_row is not None:
                on_row(rows)
    return rows


PARTS = ("rollouts", "gradients", "transfer", "targets")


def bench_scale(
    task_name: str = "close_grill",
    counts: Sequence[int] = (1, 16),
    *,
    batches: Sequence[int] | None = None,
    sequential_sample: int | None = None,
    budget: int | None = None,
    schedules: Sequence[str] = ("lockstep", "hops"),
    out_dir: Path | None = None,
    max_call_s: float = 120.0,
    parts: Sequence[str] = PARTS,
    method: str | None = None,
) -> dict[str, Any]:
    """Run the `parts` (every one by default) on this process's JAX device, the transfers with
    `method` (None: the default); write results/scale_<backend>.json and .md (with
    ``_<method>`` before the suffix for another method) after each part and each target count,
    so a run cut short keeps what it measured. A run of some parts keeps the other parts of the
    file there (measured earlier on the same device, task and method), and the targets part keeps
    the rows of target counts it does not measure, so the parts can run as separate commands."""

    method = get_method(method or DEFAULT_METHOD).name

    unknown = sorted(set(parts) - set(PARTS))
    if unknown or not parts:
        raise ValueError(f"bench scale: parts must be some of {', '.join(PARTS)}, got {', '.join(parts) or 'none'}")
    t0 = time.perf_counter()
    task = get_task(task_name)
    info = machine()
    gpu = info["backend"] != "cpu"
    batches = list(batches or ((1, 16, 256, 4096) if gpu else (1, 4, 16, 64, 256)))
    sequential_sample = sequential_sample or 16
    load_start = [round(v, 2) for v in os.getloadavg()]
    shared = (
        f"Measured on a {info['cpus']}-core machine shared with other jobs (load average {load_start[0]} at "
        "start): absolute times are inflated, ratios measured in one run under the same load."
        if not gpu
        else f"Measured on {info['device']} ({jax.device_count()} device)."
    )
    log(f"bench scale: {task.name} on {info['backend']} ({info['device']}); {shared}")
    out = Path(out_dir or RESULTS)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / (f"scale_{info['backend']}" + ("" if method == DEFAULT_METHOD else f"_{method}"))
    report: dict[str, Any] = {}
    if set(parts) != set(PARTS) and stem.with_suffix(".json").is_file():
        earlier = json.loads(stem.with_suffix(".json").read_text())
        if (earlier.get("task"), earlier.get("method", DEFAULT_METHOD), earlier.get("machine", {}).get("device")) == (
            task.name,
            method,
            info["device"],
        ):
            report = {k: earlier[k] for k in PARTS if k in earlier}
    report.update(
        {
            "task": task.name,
            "method": method,
            "T": task.steps,
            "machine": info,
            "commit": commit(),
            "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "note": shared,
            "load_start": load_start,
            "parts": list(parts),
        }
    )

    def save() -> None:
        report["load_end"] = [round(v, 2) for v in os.getloadavg()]
        report["wall_s"] = time.perf_counter() - t0
        write_page(report, stem)

    if "rollouts" in parts:
        report["rollouts"] = rollout_rows(task, ROLLOUT_ROWS_GPU if gpu else ROLLOUT_ROWS_CPU, max_call_s)
        save()
    if "gradients" in parts:
        report["gradients"] = gradient_rows(task, batches, max_call_s)
        if not gpu and max(batches) < 4096:
            report["gradients"]["capped"] = (
                f"B stops at {max(batches)} on this CPU: each B is a compile of minutes "
                "and a batch of 1024 gradients takes about a minute a call here."
            )
        save()
    if "transfer" in parts:
        report["transfer"] = whole_transfer(task, method)
        save()
    if "targets" in parts:
        others = [r for r in report.get("targets", []) if r["targets"] not in counts]

        def keep(rows: list[dict[str, Any]]) -> None:
            report["targets"] = sorted(others + list(rows), key=lambda r: r["targets"])
            save()

        targets_rows(task, counts, sequential_sample, budget, schedules, method=method, on_row=keep)
    print(markdown(report))
    log(f"bench scale: wrote {stem}.json and {stem}.md")
    return report
