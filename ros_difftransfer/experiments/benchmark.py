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
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import jax
import numpy as np

from ros_difftransfer.engine.demos import load_source
from ros_difftransfer.experiments.bench_pages import SMALL_DELTA, head_lines, page_head, write_rows
from ros_difftransfer.experiments.nodes_bench import bench_nodes, bench_via_ros, via_ros_markdown
from ros_difftransfer.experiments.records import RESULTS
from ros_difftransfer.sim.simulator import Simulator
from ros_difftransfer.sim.transfer_step import transfer_step
from ros_difftransfer.tasks import get_task
from ros_difftransfer.views.progress import iterate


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
#: The columns of bench core's page.
CORE_HEAD = (
    "| task | compile forward / gradient / vmap-8 gradient | ms per rollout: alone / in a batch of 64 | "
    "ms per value_and_grad | value_and_grad in rollouts: alone / batched | vmap-8 speed-up | "
    "transfer_step, small Δs |"
)


def cold_child(name: str, part: str) -> dict[str, Any]:
    """What a fresh process measures (run by :func:`cold_start` in a new interpreter): `part`
    "calls" times each simulator function's first call and a warm one; "transfer" a first transfer
    of the default method to one seeded random target and a second to the same target."""
    t0 = time.perf_counter()
    from ros_difftransfer.search.config import PathSearchConfig  # imported here: the import is timed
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


def core_markdown(info: dict[str, Any]) -> str:
    """bench core's rows as a markdown table, with the machine and commit."""
    lines = page_head(info, ".", CORE_HEAD)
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
            *head_lines(
                f"| task | first call / warm call: rollout | value_and_grad | {b.replace('_', ' ')} | import s | "
                "first transfer s | warm transfer s | first / warm | whole process s | N |"
            ),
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
        print(f"wrote {write_rows(bench_core(names), Path(out) if out else RESULTS, 'bench_core', core_markdown)}")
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
