"""Benchmarks that print figures (never pass/fail on a clock).

- `core`: per task, compile seconds (forward, gradient), forward control steps per second,
  milliseconds per value_and_grad and per rollout (alone and in a batch of 64: the cost of one
  gradient in rollouts, issue 14's exchange rate between the gradient and sampling methods), the
  vmap speed-up over a loop, and transfer_step wall time on the small Δs of the tests; written
  to results/bench_core.json with the machine.
  Beside them, each task's fresh-process figures (:func:`cold_start`): the first call of the
  rollout, the gradient and the default's batch against a warm call, and a first transfer
  against a second one to the same target, in a new process whose caches (compilation cache and
  exported traces) an earlier process filled.
- `nodes`: per-iteration cost of transfer_step through the nodes against in-process, and the
  nodes' start-up time (`difftransfer up`'s).
- `via-ros`: each task's default target and seeded random ones transferred through the three
  nodes (the planner's Transfer and TransferMany actions), each judged as every run is (the C
  replay, and the benchmark's judge for a kitchen task), beside the protocol's in-process run
  to the same default target; written to results/via_ros.json/.md.

The methods' comparison on held-out targets is ``difftransfer bench paper`` (ros_difftransfer.experiments.protocol).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import jax
import numpy as np
from difftransfer_interfaces.srv import TransferStep

from ros_difftransfer.engine.demos import load_source
from ros_difftransfer.experiments.protocol import commit
from ros_difftransfer.experiments.records import RESULTS, RUNS_FILE, read_runs
from ros_difftransfer.nodes.client import call_service, ros_node, transfer_many_via_ros, transfer_via_ros
from ros_difftransfer.nodes.convert import actions_msg
from ros_difftransfer.nodes.spec import TRANSFER
from ros_difftransfer.nodes.supervisor import start
from ros_difftransfer.sim.machine import machine
from ros_difftransfer.sim.simulator import Simulator, get_simulator
from ros_difftransfer.sim.transfer_step import transfer_step
from ros_difftransfer.tasks import DEG, get_task, random_targets
from ros_difftransfer.views.progress import iterate

SMALL_DELTA = (0.03, -0.03, 0.0, 0.0, 0.0, 10 * DEG)


def _timed(fn: Any, *args: Any) -> tuple[float, Any]:
    t0 = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - t0, out


def bench_core(names: list[str], repeats: int = 5, cold: bool = True) -> list[dict[str, Any]]:
    """Compile and run-time figures of the simulator and transfer_step, one row per task, and
    (`cold`) its fresh-process figures."""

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
        pop = 64  # the sampling step's and the peers' population (PathSearchConfig.population)
        rows_a, rows_d = np.repeat(a[None], pop, axis=0), np.zeros((pop, 6))
        t_rb_compile, _ = _timed(sim.rollout_batch, rows_a, rows_d)
        t_rb = min(_timed(sim.rollout_batch, rows_a, rows_d)[0] for _ in range(2))
        t_step, res = _timed(transfer_step, sim, a, np.clip(SMALL_DELTA, *task.bounds))
        rows.append(
            {
                "task": name,
                "backend": jax.default_backend(),
                "T": sim.T,
                "compile_forward_s": round(t_fwd_compile, 1),
                "compile_grad_s": round(t_grad_compile, 1),
                "forward_steps_per_s": round(sim.T / fwd),
                "ms_per_value_and_grad": round(1000 * grad, 1),
                "ms_per_rollout": round(1000 * fwd, 1),
                "ms_per_rollout_in_batch_64": round(1000 * t_rb / pop, 2),
                "value_and_grad_over_rollout": round(grad / fwd, 2),
                "value_and_grad_over_batched_rollout": round(grad / (t_rb / pop), 1),
                "compile_rollout_batch_64_s": round(t_rb_compile, 1),
                "vmap8_speedup": round(batch * grad / t_batch, 2),
                "compile_vmap_grad_s": round(t_batch_compile, 1),
                "transfer_step_s": round(t_step, 2),
                "transfer_step_iterations": res.iterations,
                "transfer_step_success": res.success,
            }
        )
        if cold:
            rows[-1]["fresh_process"] = cold_start(name)
        print(json.dumps(rows[-1]), flush=True)
    return rows


COLD_TARGET_SEED = 2300


def cold_child(name: str, part: str) -> dict[str, Any]:
    """What a fresh process measures (run by :func:`cold_start` in a new interpreter): `part`
    "calls" times each simulator function's first call and a warm one; "transfer" a first transfer
    of the default method to one seeded random target and a second to the same target."""
    t0 = time.perf_counter()
    from ros_difftransfer.search.config import PathSearchConfig
    from ros_difftransfer.sim.simulator import get_simulator

    out: dict[str, Any] = {"import_s": time.perf_counter() - t0}
    task = get_task(name)
    if part == "transfer":
        from ros_difftransfer.transfer.run import run_transfer

        target = np.random.default_rng(COLD_TARGET_SEED).uniform(*task.bounds)
        for key in ("first", "warm"):
            t = time.perf_counter()
            r = run_transfer(task, target, seed=0, write_bag=False, library=None)
            out[f"{key}_transfer_s"], out[f"{key}_success"] = time.perf_counter() - t, bool(r.success)
            out["iterations"] = r.iterations
        return out
    sim = get_simulator(task)
    a = np.tile(sim.qpos0[sim.info.arm_qpos], (sim.T, 1))
    b = PathSearchConfig().hop_population
    calls = {
        "rollout": (sim.rollout, a, np.zeros(6)),
        "value_and_grad": (sim.value_and_grad, a, np.zeros(6)),
        f"rollout_batch_{b}": (sim.rollout_batch, np.repeat(a[None], b, axis=0), np.zeros((b, 6))),
    }
    for key, (fn, *args) in calls.items():
        out[f"first_{key}_s"] = _timed(fn, *args)[0]
        out[f"warm_{key}_s"] = min(_timed(fn, *args)[0] for _ in range(3))
    return out


def cold_start(name: str) -> dict[str, Any]:
    """A task's fresh-process figures: one process fills the caches, then one times each function's
    first call and one a first transfer against a warm one (see :func:`cold_child`)."""

    def child(part: str) -> dict[str, Any]:
        code = (
            "import json; from ros_difftransfer.experiments.benchmark import cold_child; "
            f"print(json.dumps(cold_child({name!r}, {part!r})))"
        )
        t0 = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=3600)
        if done.returncode != 0:
            raise RuntimeError(f"the fresh process of {name} ({part}) failed: {done.stderr.strip()[-2000:]}")
        return {**json.loads(done.stdout.strip().splitlines()[-1]), "process_s": time.perf_counter() - t0}

    child("transfer")
    calls, transfer = child("calls"), child("transfer")
    row = {k: round(v, 3) for k, v in calls.items() if k.endswith("_s") and k != "process_s"}
    row.update(
        {
            "first_transfer_s": round(transfer["first_transfer_s"], 2),
            "warm_transfer_s": round(transfer["warm_transfer_s"], 2),
            "first_over_warm": round(transfer["first_transfer_s"] / transfer["warm_transfer_s"], 1),
            "transfer_process_s": round(transfer["process_s"], 1),
            "iterations": transfer["iterations"],
            "success": transfer["first_success"] and transfer["warm_success"],
        }
    )
    return row


def write_rows(rows: list[dict[str, Any]], out: Path, stem: str, markdown: Any) -> Path:
    """A benchmark's rows as ``out``/<stem>.json (with the machine, commit and load average they were
    measured under) and the page ``markdown(info)`` as <stem>.md; the JSON's path. `stem` may name
    the machine's JAX backend as ``{backend}``."""

    info = {"machine": machine(), "commit": commit(), "load_average": list(os.getloadavg()), "rows": rows}
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{stem.format(backend=info['machine']['backend'])}.json"
    path.write_text(json.dumps(info, indent=1) + "\n")
    path.with_suffix(".md").write_text(markdown(info))
    return path


def measured_on(info: dict[str, Any]) -> str:
    """A results page's first words: the machine, the commit and the load it was measured under."""
    m = info["machine"]
    return (
        f"Measured on {m['host']} ({m['cpus']} cores, {m['backend']}, jax {m['jax']}), commit {info['commit']}, "
        f"load average {', '.join(f'{v:.1f}' for v in info['load_average'])} at the end"
    )


def write_core(rows: list[dict[str, Any]], out: Path) -> Path:
    """bench core's rows as ``out``/bench_core.json, with the machine and commit they were measured on."""
    return write_rows(rows, out, "bench_core", core_markdown)


def core_markdown(info: dict[str, Any]) -> str:
    """bench core's rows as a markdown table, with the machine and commit."""
    lines = [
        measured_on(info) + ".",
        "",
        "| task | compile forward / gradient / vmap-8 gradient | ms per rollout: alone / in a batch of 64 | "
        "ms per value_and_grad | value_and_grad in rollouts: alone / batched | vmap-8 speed-up | "
        "transfer_step, small Δs |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in info["rows"]:
        lines.append(
            f"| {r['task']} | {r['compile_forward_s']} / {r['compile_grad_s']} / {r['compile_vmap_grad_s']} s | "
            f"{r['ms_per_rollout']} / {r['ms_per_rollout_in_batch_64']} | {r['ms_per_value_and_grad']} | "
            f"{r['value_and_grad_over_rollout']} / {r['value_and_grad_over_batched_rollout']} | "
            f"{r['vmap8_speedup']}× | {r['transfer_step_s']} s ({r['transfer_step_iterations']} it.) |"
        )
    fresh = [r for r in info["rows"] if "fresh_process" in r]
    if fresh:
        b = next(k for k in fresh[0]["fresh_process"] if k.startswith("first_rollout_batch_"))[len("first_") : -2]
        lines += [
            "",
            "A fresh process, its caches (the compilation cache and the exported traces) filled by an earlier "
            "one: each function's first call against a warm call, and the default's first transfer to a seeded "
            "random target against a second transfer to it in the same process.",
            "",
            f"| task | first call / warm call: rollout | value_and_grad | {b.replace('_', ' ')} | import s | "
            "first transfer s | warm transfer s | first / warm | whole process s | N |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for r in fresh:
            f = r["fresh_process"]
            cell = [f"{f[f'first_{k}_s']:.2f} / {f[f'warm_{k}_s']:.3f} s" for k in ("rollout", "value_and_grad", b)]
            lines.append(
                f"| {r['task']} | {' | '.join(cell)} | {f['import_s']:.1f} | {f['first_transfer_s']} | "
                f"{f['warm_transfer_s']} | {f['first_over_warm']}× | {f['transfer_process_s']} | "
                f"{f['iterations']}{'' if f['success'] else ' (failed)'} |"
            )
    return "\n".join(lines) + "\n"


def bench_nodes(name: str = "open_door", iterations: int = 20) -> dict[str, Any]:
    """Per-iteration cost of transfer_step through the nodes (transfer node, every gradient from
    the sim node) against the in-process library, in one run; and the nodes' start-up time."""

    task = get_task(name)
    source = load_source(task).actuator_targets
    delta = np.clip(SMALL_DELTA, *task.bounds)
    sim = get_simulator(task)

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
            req = TransferStep.Request(
                initial=actions_msg(task, source, np.zeros(6)),
                delta_next=list(delta),
                n_epoch=n,
                learning_rate=0.0,
                eps_t=1e-12,
                knots=0,
            )
            t = time.perf_counter()
            res = call_service(node, executor, TransferStep, f"/{TRANSFER.name}/transfer_step", req, 900.0, 30.0)
            if res is None or res.iterations != n:
                raise RuntimeError(f"transfer node did not answer with {n} iterations: {res}")
            return time.perf_counter() - t

        local(2), remote(2)  # compile both sides
        t_local, t_remote = local(iterations), remote(iterations)
    row = {
        "task": name,
        "iterations": iterations,
        "ms_per_iteration_local": round(1000 * t_local / iterations, 1),
        "ms_per_iteration_nodes": round(1000 * t_remote / iterations, 1),
        "ratio": round(t_remote / t_local, 3),
        "nodes_ready_s": round(ready, 2),
        "start_to_ready_s": round(startup, 2),
    }
    print(json.dumps(row), flush=True)
    return row


def bench_via_ros(names: list[str], n_random: int = 2, seed: int = 1, on_task: Any = None) -> list[dict[str, Any]]:
    """`via-ros`'s rows (see the module's docstring); the nodes run on this host only.
    `on_task(rows)` sees the rows so far after each task (the file is written as it goes)."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

    protocol = {
        r["task"]: r
        for r in read_runs(RUNS_FILE)
        if r["method"] == "diff-transfer" and r["target"] == "hard" and r["seed"] == 0
    }
    rows: list[dict[str, Any]] = []

    def row(name: str, target: str, out: dict[str, Any] | None, error: str | None, request_s: float) -> None:
        keep = (
            "delta_target",
            "success",
            "distance",
            "distance_unit",
            "iterations",
            "wall_s",
            "benchmark_success",
            "benchmark_distance",
            "bag",
        )
        rows.append(
            {
                "task": name,
                "target": target,
                "request_s": round(request_s, 1),
                "error": error,
                **{k: (out or {}).get(k) for k in keep},
            }
        )
        print(json.dumps(rows[-1]), flush=True)

    with start(ready_timeout=None, env={"DIFFTRANSFER_LIBRARY": "off"}) as nodes:  # every run from the source
        ready = nodes.wait_ready(900.0)
        for name in iterate(names, "bench via-ros"):
            task = get_task(name)
            t0 = time.perf_counter()
            try:
                out, error = transfer_via_ros(name, list(task.hard_target), timeout=None, use_action=True), None
            except (RuntimeError, ValueError) as e:  # a node's failure is this target's row, not the benchmark's end
                out, error = None, f"{type(e).__name__}: {e}"
            row(name, "default", out, error, time.perf_counter() - t0)
            done = rows[-1]
            done["nodes_ready_s"] = round(ready, 1)
            if name in protocol:
                p = protocol[name]
                done["in_process"] = {
                    k: p.get(k) for k in ("success", "iterations", "distance", "benchmark_success", "wall_s", "commit")
                }
            t0 = time.perf_counter()
            answers: dict[int, tuple[dict[str, Any] | None, str | None]] = {}
            targets = [list(t) for t in random_targets(task, n_random, seed)]
            try:
                transfer_many_via_ros(
                    name,
                    targets,
                    seed=seed,
                    timeout=None,
                    on_done=lambda i, o, e, got=answers: got.__setitem__(i, (o, e)),
                )
            except (RuntimeError, ValueError) as e:
                answers = {i: answers.get(i, (None, f"{type(e).__name__}: {e}")) for i in range(len(targets))}
            for i in range(len(targets)):
                o, e = answers.get(i, (None, "no answer"))
                row(name, f"random {i} (seed {seed})", o, e, (time.perf_counter() - t0) / len(targets))
            if on_task is not None:
                on_task(rows)
    return rows


def via_ros_markdown(info: dict[str, Any]) -> str:
    """bench via-ros's rows as a table, with the machine and commit."""
    lines = [
        measured_on(info) + ". Each target is "
        "transferred through the three nodes (`difftransfer bench via-ros`); `in process` is the protocol's "
        "run of the default method to the same default target (seed 0).",
        "",
        "| task | target | own judge (d) | benchmark's judge (distance) | N | wall s | in process: own / benchmark, "
        "N |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in info["rows"]:
        if r["success"] is None:
            lines.append(f"| {r['task']} | {r['target']} | not run: {r['error']} | – | – | – | – |")
            continue
        bench = (
            "–"
            if r["benchmark_success"] is None
            else f"{'pass' if r['benchmark_success'] else 'FAIL'} ({r['benchmark_distance']:.3g})"
        )
        p = r.get("in_process")
        inproc = (
            "–"
            if p is None
            else (
                f"{'pass' if p['success'] else 'FAIL'} / "
                f"{'–' if p['benchmark_success'] is None else 'pass' if p['benchmark_success'] else 'FAIL'}, "
                f"{p['iterations']}"
            )
        )
        lines.append(
            f"| {r['task']} | {r['target']} | {'pass' if r['success'] else 'FAIL'} ({r['distance']:.3g} "
            f"{r['distance_unit']}) | {bench} | {r['iterations']} | {r['wall_s']:.1f} | {inproc} |"
        )
    return "\n".join(lines) + "\n"


def main(
    what: str,
    names: list[str],
    seeds: int = 5,
    jobs: int | None = None,
    out: str | None = None,
    methods: tuple[str, ...] = (),
    targets: int | None = None,
) -> int:
    """``difftransfer bench core|nodes|via-ros`` (``bench paper`` is ros_difftransfer.experiments.protocol)."""
    if what == "core":
        print(f"wrote {write_core(bench_core(names), Path(out) if out else RESULTS)}")
        return 0
    if what == "nodes":
        bench_nodes(names[0] if len(names) == 1 else "open_door")
        return 0
    if what == "via-ros":

        def write(rows: list[dict[str, Any]]) -> Path:
            return write_rows(rows, Path(out) if out else RESULTS, "via_ros", via_ros_markdown)

        print(f"wrote {write(bench_via_ros(names, n_random=2 if targets is None else targets, on_task=write))}")
        return 0
    raise ValueError(f"unknown benchmark {what!r}: choose core, nodes, paper or via-ros")
