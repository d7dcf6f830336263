"""``difftransfer bench nodes`` and ``bench via-ros``: a transfer step through the nodes against one in
process, and transfers sent to warm nodes as a user sends them, with their pages."""

from __future__ import annotations

import json
import os
import time
from typing import Any

import numpy as np
from difftransfer_interfaces.srv import TransferStep

from ros_difftransfer.engine.demos import load_source
from ros_difftransfer.experiments.bench_pages import SMALL_DELTA, page_head
from ros_difftransfer.experiments.records import RUNS_FILE, read_runs
from ros_difftransfer.nodes.client import call_service, ros_node, transfer_many_via_ros, transfer_via_ros
from ros_difftransfer.nodes.convert import actions_msg
from ros_difftransfer.nodes.spec import TRANSFER
from ros_difftransfer.nodes.supervisor import start
from ros_difftransfer.sim.simulator import get_simulator
from ros_difftransfer.sim.transfer_step import transfer_step
from ros_difftransfer.tasks import get_task, random_targets
from ros_difftransfer.views.progress import iterate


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
    lines = page_head(
        info,
        ". Each target is transferred through the three nodes (`difftransfer bench via-ros`); `in process` is "
        "the protocol's run of the default method to the same default target (seed 0).",
        "| task | target | own judge (d) | benchmark's judge (distance) | N | wall s | "
        "in process: own / benchmark, N |",
    )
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
