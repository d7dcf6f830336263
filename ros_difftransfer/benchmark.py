"""Benchmarks that print figures (never pass/fail on a clock).

- `core`: per task, compile seconds (forward, gradient), forward control steps per second,
  milliseconds per value_and_grad, the vmap speed-up over a loop, and transfer_step wall time
  on the small Δs of the tests.
- `nodes`: per-iteration cost of transfer_step through the nodes against in-process, and the
  nodes' start-up time (`difftransfer up`'s).
- `methods`: tasks x seeds x {diff-transfer, direct, linear, lambda0} on the default hard
  targets: success rate, N̄ ± σ, d̄ ± σ, wall time; each run's JSON line to a file.
"""

from __future__ import annotations

import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from ros_difftransfer.progress import RunsProgress, iterate
from ros_difftransfer.tasks import DEG, get_task

SMALL_DELTA = (0.03, -0.03, 0.0, 0.0, 0.0, 10 * DEG)
PAPER_TABLE1 = {  # Diff-Transfer's N̄ and d̄ in the paper's Table 1
    "change_clock": (55.6, 3.72), "close_grill": (66.4, 1.80), "open_door": (57.8, 0.64), "open_drawer": (123.8, 0.06),
}


def _timed(fn: Any, *args: Any) -> tuple[float, Any]:
    t0 = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - t0, out


def bench_core(names: list[str], repeats: int = 5) -> list[dict[str, Any]]:
    """Compile and run-time figures of the simulator and transfer_step, one row per task."""
    import jax

    from ros_difftransfer.demos import load_source
    from ros_difftransfer.sim import Simulator
    from ros_difftransfer.transfer_step import transfer_step

    rows = []
    for name in iterate(names, "bench core"):
        task = get_task(name)
        sim = Simulator(task)
        a = load_source(task).actuator_targets
        zero = np.zeros(6)
        t_fwd_compile, _ = _timed(sim.rollout, a, zero)
        t_grad_compile, _ = _timed(sim.value_and_grad, a, zero)
        fwd = min(_timed(sim.rollout, a, zero)[0] for _ in range(repeats))
        grad = min(_timed(sim.value_and_grad, a, zero)[0] for _ in range(repeats))
        batch = 8
        deltas = np.zeros((batch, 6))
        deltas[:, 0] = np.linspace(-0.02, 0.02, batch)
        stack = np.repeat(a[None], batch, axis=0)
        t_batch_compile, _ = _timed(sim.value_and_grad_batch, stack, deltas)
        t_batch = min(_timed(sim.value_and_grad_batch, stack, deltas)[0] for _ in range(2))
        t_step, res = _timed(transfer_step, sim, a, np.clip(SMALL_DELTA, *task.bounds))
        rows.append({
            "task": name, "backend": jax.default_backend(), "T": sim.T,
            "compile_forward_s": round(t_fwd_compile, 1), "compile_grad_s": round(t_grad_compile, 1),
            "forward_steps_per_s": round(sim.T / fwd), "ms_per_value_and_grad": round(1000 * grad, 1),
            "vmap8_speedup": round(batch * grad / t_batch, 2), "compile_vmap_grad_s": round(t_batch_compile, 1),
            "transfer_step_s": round(t_step, 2), "transfer_step_iterations": res.iterations,
            "transfer_step_success": res.success,
        })
        print(json.dumps(rows[-1]), flush=True)
    return rows


def bench_nodes(name: str = "open_door", iterations: int = 20) -> dict[str, Any]:
    """Per-iteration cost of transfer_step through the nodes (transfer node, every gradient from
    the sim node) against the in-process library, in one run; and the nodes' start-up time."""
    from difftransfer_interfaces.srv import TransferStep

    from ros_difftransfer.demos import load_source
    from ros_difftransfer.nodes.convert import actions_msg
    from ros_difftransfer.nodes.client import call_service, ros_node
    from ros_difftransfer.nodes.spec import TRANSFER
    from ros_difftransfer.nodes.supervisor import start
    from ros_difftransfer.sim import get_simulator
    from ros_difftransfer.transfer_step import transfer_step

    task = get_task(name)
    source = load_source(task).actuator_targets
    delta = np.clip(SMALL_DELTA, *task.bounds)
    sim = get_simulator(name)

    def local(n: int) -> float:
        t0 = time.perf_counter()
        r = transfer_step(sim, source, delta, n_epoch=n, eps_t=1e-12)
        assert r.iterations == n
        return time.perf_counter() - t0

    t0 = time.perf_counter()
    with start(ready_timeout=None) as nodes, ros_node("difftransfer_bench") as (node, executor):
        ready = nodes.wait_ready(900.0)
        startup = time.perf_counter() - t0

        def remote(n: int) -> float:
            req = TransferStep.Request(initial=actions_msg(task, source, np.zeros(6)), delta_next=list(delta),
                                       n_epoch=n, learning_rate=0.0, eps_t=1e-12, knots=0)
            t = time.perf_counter()
            res = call_service(node, executor, TransferStep, f"/{TRANSFER.name}/transfer_step", req, 900.0, 30.0)
            if res is None or res.iterations != n:
                raise RuntimeError(f"transfer node did not answer with {n} iterations: {res}")
            return time.perf_counter() - t

        local(2), remote(2)  # compile both sides
        t_local, t_remote = local(iterations), remote(iterations)
    row = {"task": name, "iterations": iterations, "ms_per_iteration_local": round(1000 * t_local / iterations, 1),
           "ms_per_iteration_nodes": round(1000 * t_remote / iterations, 1), "ratio": round(t_remote / t_local, 3),
           "nodes_ready_s": round(ready, 2), "start_to_ready_s": round(startup, 2)}
    print(json.dumps(row), flush=True)
    return row


def _one_run(job: tuple[str, str, int, int]) -> dict[str, Any]:
    from ros_difftransfer.path_search import PathSearchConfig
    from ros_difftransfer.run import run_transfer

    name, method, seed, budget = job
    task = get_task(name)
    cfg = PathSearchConfig(budget=budget) if budget else None
    r = run_transfer(name, task.hard_target, method=method, seed=seed, config=cfg, write_bag=False)
    out = r.to_json()
    out.pop("params", None)
    return out


def bench_methods(names: list[str], seeds: int, methods: tuple[str, ...], jobs: int, out: Path,
                  budget: int = 0) -> list[dict[str, Any]]:
    """Every (task, method, seed) run on the hard targets, `jobs` processes at a time.

    Each run's JSON line is appended to `out` as it finishes; runs already in `out` are kept and
    not run again, so a table interrupted by a time limit resumes where it stopped."""
    done = read_runs(out) if out.exists() else []
    have = {(r["task"], r["method"], r["seed"]) for r in done}
    work = [(n, m, s, budget) for m in methods for n in names for s in range(seeds) if (n, m, s) not in have]
    results = [r for r in done if r["task"] in names and r["method"] in methods and r["seed"] < seeds]
    if results:
        print(f"{len(results)} runs already in {out}; {len(work)} to run", flush=True)
    # One run per task first, in parallel: its compiles fill the persistent JAX cache, so the
    # other processes load the executables instead of all compiling the same task at once.
    # Direct runs are the short ones, so they do this and come last otherwise.
    first: dict[str, tuple[str, str, int, int]] = {}
    for w in sorted(work, key=lambda w: w[1] != "direct"):
        first.setdefault(w[0], w)
    rest = sorted((w for w in work if w not in first.values()), key=lambda w: w[1] == "direct")
    phases = [list(first.values()), rest]
    with ProcessPoolExecutor(max_workers=jobs) as pool, out.open("a") as fh, \
            RunsProgress(len(work), "bench methods", file=sys.stdout) as progress:
        for phase in phases:
            for fut in as_completed([pool.submit(_one_run, w) for w in phase]):
                r = fut.result()
                fh.write(json.dumps(r) + "\n")
                fh.flush()
                results.append(r)
                progress.write(f"{r['task']:13s} {r['method']:13s} seed {r['seed']}: success {r['success']}  "
                               f"N {r['iterations']}  d {r['distance']:.3g} {r['distance_unit']}  {r['wall_s']:.0f} s")
                progress.advance()
    return results


def read_runs(path: Path) -> list[dict[str, Any]]:
    """The runs of a `bench methods` JSON-lines file; a torn last line (a killed run) is skipped."""
    runs = []
    for line in path.read_text().splitlines():
        try:
            runs.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return runs


def format_table(results: list[dict[str, Any]]) -> str:
    """Success rate, N̄ ± σ and d̄ ± σ per task and method, with the paper's Table 1 beside."""
    lines = [f"{'task':13s} {'method':13s} {'success':>8s} {'N mean±sd':>14s} {'d mean±sd':>18s} {'wall s':>8s}  paper N/d"]
    keys = sorted({(r["task"], r["method"]) for r in results})
    for task, method in keys:
        rs = [r for r in results if r["task"] == task and r["method"] == method]
        n = np.array([r["iterations"] for r in rs], float)
        d = np.array([r["distance"] for r in rs], float)
        ok = sum(r["success"] for r in rs)
        paper = PAPER_TABLE1[task] if method == "diff-transfer" else ("", "")
        lines.append(f"{task:13s} {method:13s} {ok:>3d}/{len(rs):<4d} {n.mean():7.1f}±{n.std():<6.1f} "
                     f"{d.mean():9.3g}±{d.std():<8.2g} {np.mean([r['wall_s'] for r in rs]):8.1f}  {paper[0]} {paper[1]}")
    return "\n".join(lines)


def main(what: str, names: list[str], seeds: int = 5, jobs: int | None = None, out: str | None = None,
         methods: tuple[str, ...] = ("diff-transfer", "direct", "linear", "lambda0")) -> int:
    if what == "core":
        bench_core(names)
        return 0
    if what == "nodes":
        bench_nodes(names[0] if len(names) == 1 else "open_door")
        return 0
    jobs = jobs or max(1, (os.cpu_count() or 2) // 2)
    path = Path(out or "bench_methods.jsonl")
    results = bench_methods(names, seeds, methods, jobs, path)
    print(format_table(results))
    print(f"runs written to {path}")
    return 0
