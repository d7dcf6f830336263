"""``difftransfer bench physics``: how well a task's simulator does what the methods rely on.

Per task, with its own physics settings (the kitchen tasks' `KitchenScene`):

- MJX against the C engine: the largest difference of the object joint over the source actions'
  rollout, at Δs = 0 and at a few seeded random targets (task unit);
- MJX's gradient against central finite differences of L_task along seeded random directions in
  the knot space the optimisers search, at several step sizes (relative error of the best);
- for a task with a benchmark, the benchmark's own judgement of the source demonstration;
- milliseconds per rollout and per value_and_grad (warm, the fastest of a few), and per rollout
  in a batch of 64;
- for a kitchen task, the settings the scene's were chosen from: the source demonstration's
  final object joint in the C engine at physics steps of 2-10 ms with 1, 2 and 4 solver
  iterations, and with all of each finger's pads, against the benchmark's own replay;
- for a kitchen task, how many of the held-out targets the source actions solve untransferred,
  by each judge.

Figures, not pass/fail: written to ``results/physics_<backend>.json`` and ``.md``.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from ros_difftransfer.engine.demos import load_source
from ros_difftransfer.engine.judge import judge
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.engine.scene import load_model, scene_facts
from ros_difftransfer.experiments.bench_pages import head_lines, page_head, write_rows
from ros_difftransfer.experiments.protocol import commit, held_out_targets
from ros_difftransfer.experiments.records import RESULTS
from ros_difftransfer.sim.knots import KnotSpace
from ros_difftransfer.sim.machine import machine
from ros_difftransfer.sim.simulator import get_simulator
from ros_difftransfer.tasks import get_task, random_targets
from ros_difftransfer.views.progress import iterate

EPSILONS = (1e-2, 1e-3, 1e-4)
DIRECTIONS = 3
TARGETS = 4
#: The columns of bench physics's page.
PHYSICS_HEAD = (
    "| task | physics step, solver iterations, steps per control step, pairs | MJX vs C, max over "
    f"{TARGETS + 1} Δs | gradient vs finite differences (median best relative error) | ms per rollout: alone / "
    "in a batch of 64 | ms per value_and_grad | source demonstration: own d / benchmark's distance |"
)


def _fastest(fn: Any, *args: Any, repeats: int = 3) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(*args)
        best = min(best, time.perf_counter() - t0)
    return float(best)


def gradient_check(sim: Any, actions: np.ndarray, delta: np.ndarray, seed: int = 0) -> dict[str, Any]:
    """MJX's directional derivative of L_task against central differences along `DIRECTIONS`
    seeded unit directions of the knot space (each actuator's step scale applied)."""

    space = KnotSpace.around(actions, 16, sim.ctrl_low - 10.0, sim.ctrl_high + 10.0, sim.task.robot.scale)
    loss, grad, _ = sim.value_and_grad(actions, delta)
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(DIRECTIONS):
        v = rng.standard_normal(space.shape)
        v /= np.linalg.norm(v)
        analytic = float(np.sum(space.theta_grad(grad) * v))
        numeric = {}
        for eps in EPSILONS:
            up, down = space.actions(eps * v), space.actions(-eps * v)
            numeric[eps] = (sim.rollout(up, delta).loss - sim.rollout(down, delta).loss) / (2 * eps)
        errors = {eps: abs(n - analytic) / max(abs(analytic), abs(n), 1e-12) for eps, n in numeric.items()}
        rows.append(
            {
                "analytic": analytic,
                "numeric": {str(e): n for e, n in numeric.items()},
                "best_relative_error": min(errors.values()),
            }
        )
    return {
        "loss": float(loss),
        "grad_norm": float(np.linalg.norm(grad)),
        "finite": bool(np.all(np.isfinite(grad))),
        "directions": rows,
        "median_best_relative_error": float(np.median([r["best_relative_error"] for r in rows])),
    }


SWEEP_STEPS = (0.002, 0.004, 0.008, 0.01)
SWEEP_ITERATIONS = (1, 2, 4)
#: Which of each finger's 13 collision geoms collide: every one (the tasks'), or four (its tip
#: capsule, two lower ones and its box).
SWEEP_PADS = {"all": (), "four": (0, 4, 8, 12)}


def settings_sweep(task: Any, actions: np.ndarray) -> list[dict[str, Any]]:
    """The source actions' final object joint (task unit) in the C engine under other kitchen
    scene settings: each physics step and solver iteration count (the control step kept), with
    every finger pad and with four of each finger's (`SWEEP_PADS`)."""

    control_dt = task.kitchen.timestep * task.substeps
    rows = []
    for step in SWEEP_STEPS:
        for iterations in SWEEP_ITERATIONS:
            for label, pads in SWEEP_PADS.items():
                scene = dataclasses.replace(task.kitchen, timestep=step, iterations=iterations, pads=pads)
                variant = dataclasses.replace(task, kitchen=scene, substeps=int(round(control_dt / step)))
                q = float(replay(variant, actions, np.zeros(6)).object_joint[-1])
                rows.append(
                    {
                        "timestep": step,
                        "iterations": iterations,
                        "pads": label,
                        "final": float(task.to_unit(q)),
                        "success": variant.succeeded(q),
                    }
                )
    return rows


def source_untransferred(task: Any, actions: np.ndarray) -> dict[str, int]:
    """How many of the protocol's held-out targets the source actions solve as they are."""

    targets = held_out_targets(task)
    dt = scene_facts(task).control_dt
    return {
        "targets": len(targets),
        "own": sum(replay(task, actions, np.array(t.delta)).success for t in targets),
        "benchmark": sum(judge(task, actions, np.array(t.delta), dt).success for t in targets),
    }


def bench_task(name: str) -> dict[str, Any]:
    """One task's row (see the module's docstring)."""

    task = get_task(name)
    sim = get_simulator(task)
    m = load_model(task)
    actions = load_source(task).actuator_targets
    targets = [np.zeros(6), *random_targets(task, TARGETS, seed=99)]
    agreement = []
    for delta in targets:
        c = replay(task, actions, delta).object_joint
        q = sim.rollout(actions, delta).object_joint
        agreement.append(float(np.max(np.abs(task.to_unit(q) - task.to_unit(c)))))
    row: dict[str, Any] = {
        "task": name,
        "timestep": float(m.opt.timestep),
        "solver_iterations": int(m.opt.iterations),
        "substeps": task.substeps,
        "control_dt": scene_facts(task).control_dt,
        "steps": task.steps,
        "contact_pairs": int(m.npair),
        "gravity": float(m.opt.gravity[2]),
        "mjx_vs_c_max": max(agreement),
        "mjx_vs_c_at_zero": agreement[0],
        "unit": task.unit,
        "gradient": gradient_check(sim, actions, np.zeros(6)),
        "ms_per_rollout": 1000 * _fastest(sim.rollout, actions, np.zeros(6)),
        "ms_per_value_and_grad": 1000 * _fastest(sim.value_and_grad, actions, np.zeros(6)),
    }
    batch = np.repeat(actions[None], 64, axis=0)
    sim.rollout_batch(batch, np.zeros((64, 6)))
    row["ms_per_rollout_in_batch_64"] = 1000 * _fastest(sim.rollout_batch, batch, np.zeros((64, 6)), repeats=2) / 64
    if task.benchmark is not None:
        verdict = judge(task, actions, np.zeros(6), scene_facts(task).control_dt)
        row["benchmark_source"] = {
            "element": verdict.element,
            "state": verdict.state.tolist(),
            "distance": verdict.distance,
            "success": verdict.success,
        }
        row["own_source"] = {"distance": replay(task, actions, np.zeros(6)).distance}
        row["settings"] = settings_sweep(task, actions)
        row["source_untransferred"] = source_untransferred(task, actions)
    return row


def physics_markdown(info: dict[str, Any]) -> str:
    """bench physics's rows as a page: a row per task, then each kitchen task's physics settings."""
    lines = page_head(info, "; a row measured at another commit names it.", PHYSICS_HEAD)
    for r in info["rows"]:
        bench = r.get("benchmark_source")
        source = (
            (
                f"{r['own_source']['distance']:.3g} {r['unit']} / {bench['distance']:.3g} "
                f"({'pass' if bench['success'] else 'FAIL'})"
            )
            if bench
            else "no benchmark"
        )
        at = f" (commit {r['commit']})" if r.get("commit") not in (None, info["commit"]) else ""
        lines.append(
            f"| {r['task']}{at} | {r['timestep'] * 1000:g} ms, {r['solver_iterations']}, {r['substeps']}, "
            f"{r['contact_pairs']} | {r['mjx_vs_c_max']:.3g} {r['unit']} | "
            f"{r['gradient']['median_best_relative_error']:.2g} (|g| {r['gradient']['grad_norm']:.3g}) | "
            f"{r['ms_per_rollout']:.0f} / {r['ms_per_rollout_in_batch_64']:.1f} | "
            f"{r['ms_per_value_and_grad']:.0f} | {source} |"
        )
    for r in info["rows"]:
        if "settings" not in r:
            continue
        b = r["benchmark_source"]
        u = r["source_untransferred"]
        lines += [
            "",
            f"### {r['task']}: the source demonstration's final {r['unit']} under other settings "
            f"(goal {get_task(r['task']).goal:g}; the benchmark's own replay: {b['state'][0]:.3g} rad or m, "
            f"{'pass' if b['success'] else 'FAIL'})",
            "",
            *head_lines("| physics step | solver iterations | every pad | four pads a finger |"),
        ]
        cells: dict[tuple[float, int], dict[str, str]] = {}
        for s in r["settings"]:
            cells.setdefault((s["timestep"], s["iterations"]), {})[s["pads"]] = (
                f"{s['final']:.3g}{'' if s['success'] else ' (fail)'}"
            )
        for (step, iterations), c in cells.items():
            lines.append(f"| {step * 1000:g} ms | {iterations} | {c.get('all', '–')} | {c.get('four', '–')} |")
        lines += [
            "",
            f"The source actions, untransferred, solve {u['own']} of the {u['targets']} held-out targets "
            f"by the project's judge and {u['benchmark']} by the benchmark's.",
        ]
    return "\n".join(lines) + "\n"


def merged(rows: list[dict[str, Any]], previous: Path, revision: str) -> list[dict[str, Any]]:
    """`rows` (measured at `revision`) and, after them, the rows of `previous` (a physics JSON)
    for the tasks not measured now, each row naming the commit it was measured at."""

    old = json.loads(previous.read_text()) if previous.is_file() else {"rows": [], "commit": None}
    done = {r["task"] for r in rows}
    return [
        *({**r, "commit": revision} for r in rows),
        *({"commit": old["commit"], **r} for r in old["rows"] if r["task"] not in done),
    ]


def main(names: list[str], out: str | None = None) -> int:
    """Measure `names`; the file keeps the rows of the other tasks from its last run."""

    rows = [bench_task(name) for name in iterate(names, "bench physics")]
    folder = Path(out) if out else RESULTS
    rows = merged(rows, folder / f"physics_{machine()['backend']}.json", commit())
    print(f"wrote {write_rows(rows, folder, 'physics_{backend}', physics_markdown)}")
    return 0
