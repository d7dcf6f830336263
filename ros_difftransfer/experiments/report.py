"""results/README.md from the protocol's runs: the paper's two tables, the sampling peers, when
the path search pays, and every target — each number computed here from the committed file.

Means and standard deviations (population σ) are given over the successful runs and over all
runs, each labelled; a cell with no run reads "–". Pure Python and NumPy: a test renders a small
committed fixture and compares the text exactly.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from ros_difftransfer.engine.judge import CHAIN, CHANGES
from ros_difftransfer.experiments.records import deciding

Run = dict[str, Any]

TASK_ORDER = ("close_grill", "change_clock", "open_door", "open_drawer")
TASK_LABEL = {
    "close_grill": "Close Grill",
    "change_clock": "Change Clock",
    "open_door": "Open Door",
    "open_drawer": "Open Drawer",
}
KITCHEN_ORDER = ("kitchen_microwave", "kitchen_slide_cabinet", "kitchen_light_switch", "kitchen_knob")
KITCHEN_METHODS = ("diff-transfer", "diff-transfer-paper", "direct", "dmp", "cem", "mppi")
LABEL = {
    "diff-transfer": "Diff-Transfer (default)",
    "diff-transfer-paper": "Diff-Transfer (paper's Alg. 2)",
    "lambda0": "λ_t = 0",
    "linear": "Linear Interpolation",
    "direct": "Direct Transfer",
    "maml": "MAML",
    "dmp": "DMP",
    "cem": "CEM",
    "mppi": "MPPI",
}
#: The methods whose result does not depend on the seed (the protocol runs them once; a test checks the registry).
DETERMINISTIC = frozenset({"direct", "linear", "dmp"})
#: The paper's Table 1: Diff-Transfer (N̄, σ_N, d̄, σ_d); MAML and DMG (d, success); Direct (N, d, success).
PAPER_T1 = {
    "change_clock": {
        "diff": ("55.6", "61.1", "3.72", "1.38"),
        "maml": ("10.27", False),
        "dmp": ("27.46", False),
        "direct": ("1000+", "19.66", False),
    },
    "close_grill": {
        "diff": ("66.4", "11.5", "1.80", "0.55"),
        "maml": ("18.54", False),
        "dmp": ("56.71", False),
        "direct": ("1000+", "8.53", False),
    },
    "open_door": {
        "diff": ("57.8", "38.2", "0.64", "0.43"),
        "maml": ("9.20", False),
        "dmp": ("41.91", False),
        "direct": ("255", "1.40", True),
    },
    "open_drawer": {
        "diff": ("123.8", "103.9", "0.06", "0.00"),
        "maml": ("0.08", False),
        "dmp": ("0.18", False),
        "direct": ("1000+", "0.12", False),
    },
}
#: The paper's Table 2: λ_t = 0 (N̄, σ_N, d̄, σ_d) and Linear Interpolation (N, success, d).
PAPER_T2 = {
    "change_clock": {"lambda0": ("51.0", "28.7", "3.23", "1.70"), "linear": ("68.0", True, "5.43")},
    "close_grill": {"lambda0": ("96.6", "28.4", "2.45", "0.55"), "linear": ("157.0", True, "3.36")},
    "open_door": {"lambda0": ("185.4", "118.3", "2.78", "2.16"), "linear": ("113.0", True, "4.11")},
    "open_drawer": {"lambda0": ("527.0", "712.0", "0.06", "0.00"), "linear": ("309.0", False, "0.38")},
}


def _ms(values: Sequence[float], digits: int = 1) -> str:
    """``mean ± σ`` of `values` (– when empty)."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], float)
    if v.size == 0:
        return "–"
    return f"{v.mean():.{digits}f} ± {v.std():.{digits}f}"


def _d(values: Sequence[float], unit: str) -> str:
    v = np.asarray([x for x in values if math.isfinite(x)], float)
    if v.size == 0:
        return "–"
    digits = 2 if unit == "deg" else 4
    return f"{v.mean():.{digits}f} ± {v.std():.{digits}f} {'°' if unit == 'deg' else 'm'}"


def _mean(values: Iterable[float], fmt: str = "{:.1f}") -> str:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return fmt.format(float(np.mean(v))) if v else "–"


def _tick(ok: bool) -> str:
    return "✓" if ok else "×"


def _steps(r: Run) -> int:
    return int(r["cost"]["forward_steps"]) + int(r["cost"]["backward_steps"])


class Runs:
    """The runs of a protocol, indexed by task and method."""

    def __init__(self, runs: Iterable[Run]) -> None:
        self.all = list(runs)
        self.by: dict[tuple[str, str], list[Run]] = defaultdict(list)
        for r in self.all:
            self.by[r["task"], r["method"]].append(r)
        self.tasks = [t for t in TASK_ORDER if any(r["task"] == t for r in self.all)]

    def get(self, task: str, method: str, where: Callable[[Run], bool] | None = None) -> list[Run]:
        return [r for r in self.by.get((task, method), []) if where is None or where(r)]

    def unit(self, task: str) -> str:
        return next((r["distance_unit"] for r in self.all if r["task"] == task), "deg")

    def zero_gradient_targets(self, task: str) -> set[str]:
        """Targets where Direct Transfer's first gradient is exactly zero (the source never touches
        the moved object): it stops at its first iteration."""
        return {
            r["target"] for r in self.get(task, "direct") if r["reason"] == "zero gradient" and r["iterations"] <= 1
        }


def _row_stats(runs: list[Run], unit: str) -> list[str]:
    ok = [r for r in runs if r["success"]]
    if not runs:
        return ["–"] * 5
    n_ok = [r["iterations"] for r in ok]
    return [
        f"{len(ok)}/{len(runs)}",
        _ms(n_ok),
        _d([r["distance"] for r in ok], unit),
        _ms([r["iterations"] for r in runs]),
        _d([r["distance"] for r in runs], unit),
    ]


def _table(head: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "|".join(" --- " for _ in head) + "|"]
    out += ["| " + " | ".join(row) + " |" for row in rows]
    return out + [""]


STATS_HEAD = ["success", "N̄ ± σ (successes)", "d̄ ± σ (successes)", "N̄ ± σ (all runs)", "d̄ ± σ (all runs)"]


def _paper_t1(task: str, method: str) -> str:
    p = PAPER_T1[task]
    if method in ("diff-transfer", "diff-transfer-paper"):
        n, sn, d, sd = p["diff"]
        return f"N̄ {n} ± {sn}, d̄ {d} ± {sd}, 5/5"
    if method in ("maml", "dmp"):
        d, ok = p[method]
        return f"d {d}, {_tick(ok)}"
    if method == "direct":
        n, d, ok = p["direct"]
        return f"N {n}, d {d}, {_tick(ok)}"
    return ""


def _paper_t2(task: str, method: str) -> str:
    if method == "diff-transfer-paper":
        return _paper_t1(task, method)
    p = PAPER_T2[task][method]
    if method == "lambda0":
        return f"N̄ {p[0]} ± {p[1]}, d̄ {p[2]} ± {p[3]}, 5/5"
    return f"N {p[0]}, d {p[2]}, {_tick(p[1])}"


def method_table(runs: Runs, methods: Sequence[str], paper: Callable[[str, str], str] | None) -> list[str]:
    """One row per task and method: success, N̄ and d̄ over successes and over all runs, wall time."""
    head = ["task", "method", *STATS_HEAD, "wall s (mean)"] + (["the paper"] if paper else [])
    rows = []
    for task in runs.tasks:
        for m in methods:
            rs = runs.get(task, m)
            if not rs:
                continue
            row = [TASK_LABEL[task], LABEL.get(m, m), *_row_stats(rs, runs.unit(task)), _mean(r["wall_s"] for r in rs)]
            if m == "maml":
                row[5] += f" (+ {_mean((r.get('iterations_offline', 0) for r in rs), '{:.0f}')} meta-training)"
            rows.append(row + ([paper(task, m)] if paper else []))
    return _table(head, rows)


def peers_table(runs: Runs, default: str = "diff-transfer", peers: Sequence[str] = ("cem", "mppi")) -> list[str]:
    """The default against each sampling peer on the same (target, seed) pairs: success, the wall
    time per solved run (all the pairs' wall over their successes, so a failure's time counts),
    then, on the pairs both solved, mean wall time, simulated steps (forward + backward),
    rollouts, gradient evaluations, batched calls and d of each."""
    head = [
        "task",
        "peer",
        "default / peer success",
        "wall s per solved run: default / peer",
        "both solved",
        "wall s: default / peer",
        "steps: default / peer",
        "rollouts: default / peer",
        "gradients: default / peer",
        "calls: default / peer",
        "d̄: default / peer",
        "peer-solved runs the default missed",
    ]
    rows = []
    for task in runs.tasks:
        mine = {(r["target"], r["seed"]): r for r in runs.get(task, default)}
        for peer in peers:
            theirs = {(r["target"], r["seed"]): r for r in runs.get(task, peer)}
            pairs = [k for k in theirs if k in mine]
            if not pairs:
                continue
            both = [k for k in pairs if mine[k]["success"] and theirs[k]["success"]]
            missed = sorted(f"{t} s{s}" for t, s in pairs if theirs[t, s]["success"] and not mine[t, s]["success"])

            def pair(f: Callable[[Run], float], fmt: str = "{:.1f}", mine=mine, theirs=theirs, both=both) -> str:
                return f"{_mean((f(mine[k]) for k in both), fmt)} / {_mean((f(theirs[k]) for k in both), fmt)}"

            unit = runs.unit(task)
            digits = "{:.2f}" if unit == "deg" else "{:.4f}"
            rows.append(
                [
                    TASK_LABEL[task],
                    LABEL[peer],
                    f"{sum(mine[k]['success'] for k in pairs)}/{len(pairs)} / "
                    f"{sum(theirs[k]['success'] for k in pairs)}/{len(pairs)}",
                    f"{_per_solved([mine[k] for k in pairs])} / {_per_solved([theirs[k] for k in pairs])}",
                    str(len(both)),
                    pair(lambda r: r["wall_s"], "{:.2f}"),
                    pair(_steps, "{:.0f}"),
                    pair(lambda r: r["cost"]["rollouts"], "{:.0f}"),
                    pair(lambda r: r["cost"]["gradient_evals"], "{:.0f}"),
                    pair(lambda r: r["cost"]["batched_calls"], "{:.0f}"),
                    pair(lambda r: r["distance"], digits),
                    ", ".join(missed) or "none",
                ]
            )
    return _table(head, rows)


def _per_solved(rs: Sequence[Run]) -> str:
    """All the runs' wall time over their successes, in seconds ("–" without a success)."""
    solved = sum(bool(r["success"]) for r in rs)
    return f"{sum(r['wall_s'] for r in rs) / solved:.2f}" if solved else "–"


def split_table(
    runs: Runs,
    split_head: str,
    split: Callable[[str], Sequence[tuple[str, set[str]]]],
    methods: Sequence[str] = ("direct", "diff-transfer", "diff-transfer-paper"),
) -> list[str]:
    """The methods on groups of each task's targets: `split(task)` gives (label, target ids) pairs."""
    head = ["task", split_head, "targets", *[f"{LABEL[m]}: success, N̄ (successes)" for m in methods]]
    rows = []
    for task in runs.tasks:
        for label, ids in split(task):
            if not ids:
                continue
            cells = []
            for m in methods:
                rs = runs.get(task, m, lambda r, ids=ids: r["target"] in ids)
                ok = [r for r in rs if r["success"]]
                cells.append(f"{len(ok)}/{len(rs)}, {_mean(r['iterations'] for r in ok)}" if rs else "–")
            rows.append([TASK_LABEL[task], label, str(len(ids)), *cells])
    return _table(head, rows)


def contact_table(runs: Runs) -> list[str]:
    """The methods split by whether Direct Transfer's first gradient is zero at the target."""

    def split(task: str) -> list[tuple[str, set[str]]]:
        zero = runs.zero_gradient_targets(task)
        known = {r["target"] for r in runs.get(task, "direct")}
        return [("zero (no contact)", zero), ("non-zero (contact)", known - zero)]

    return split_table(runs, "Direct's first gradient", split)


def direct_outcome_table(runs: Runs) -> list[str]:
    """The methods split by whether Direct Transfer solved the target."""

    def split(task: str) -> list[tuple[str, set[str]]]:
        direct = runs.get(task, "direct")
        solved = {r["target"] for r in direct if r["success"]}
        return [("solved", solved), ("failed", {r["target"] for r in direct} - solved)]

    return split_table(runs, "Direct Transfer", split)


def above_direct(runs: Runs, method: str = "diff-transfer") -> list[str]:
    """The targets Direct Transfer solved where `method`'s N̄ over its successes is above Direct's N."""
    above = []
    for task in runs.tasks:
        for d in runs.get(task, "direct", lambda r: r["success"]):
            ok = runs.get(task, method, lambda r, d=d: r["target"] == d["target"] and r["success"])
            if ok and float(np.mean([r["iterations"] for r in ok])) > d["iterations"]:
                above.append(
                    f"{TASK_LABEL[task]} {d['target']} ({_mean(r['iterations'] for r in ok)} against {d['iterations']})"
                )
    return [
        f"Targets Direct Transfer solved where {LABEL[method]}'s N̄ over its successes is above Direct's N: "
        f"{', '.join(above) or 'none'}.",
        "",
    ]


def target_table(runs: Runs, methods: Sequence[str]) -> list[str]:
    """Every target: its Δs and, per method, successes out of runs and N̄ over the successes."""
    present = [m for m in methods if any(r["method"] == m for r in runs.all)]
    head = ["task", "target", "dx, dy [cm], dyaw [°]", *[LABEL.get(m, m) for m in present]]
    rows = []
    for task in runs.tasks:
        ids = sorted({r["target"] for r in runs.all if r["task"] == task}, key=lambda t: (t == "hard", t))
        for t in ids:
            delta = next(r["delta_target"] for r in runs.all if r["task"] == task and r["target"] == t)
            cells = []
            for m in present:
                rs = runs.get(task, m, lambda r, t=t: r["target"] == t)
                ok = [r for r in rs if r["success"]]
                cells.append(f"{len(ok)}/{len(rs)} ({_mean((r['iterations'] for r in ok), '{:.0f}')})" if rs else "–")
            rows.append(
                [
                    TASK_LABEL[task],
                    t,
                    f"{100 * delta[0]:.1f}, {100 * delta[1]:.1f}, {math.degrees(delta[5]):.1f}",
                    *cells,
                ]
            )
    return _table(head, rows)


def failures(runs: Runs, method: str = "diff-transfer") -> list[str]:
    """Every failed run of `method`, with the reason it ended."""
    bad = [r for r in runs.all if r["method"] == method and not r["success"]]
    if not bad:
        return [f"Every run of {LABEL[method]} succeeded.", ""]
    lines = [f"Failed runs of {LABEL[method]} ({len(bad)}):", ""]
    lines += [
        f"- {TASK_LABEL.get(r['task'], r['task'])} {r['target']} seed {r['seed']}: {r['reason']}, "
        f"d {r['distance']:.3g} {r['distance_unit']}, N {r['iterations']}"
        for r in sorted(bad, key=lambda r: (r["task"], r["target"]))
    ]
    return lines + [""]


def machines(runs: Runs) -> list[str]:
    seen: dict[tuple[Any, ...], int] = defaultdict(int)
    for r in runs.all:
        m = r.get("machine", {})
        seen[
            m.get("host"),
            m.get("cpu", "CPU not recorded"),
            m.get("cpus"),
            m.get("backend"),
            m.get("device"),
            m.get("jax"),
        ] += 1
    commits = sorted({r.get("commit", "unknown") for r in runs.all})
    dates = sorted(r.get("date", "") for r in runs.all)
    lines = ["Machines (host, CPU, cores, JAX backend, device, jax; runs):", ""]
    lines += [
        f"- {h}, {cpu}, {c} cores, {b}, {d}, jax {j}: {n} runs"
        for (h, cpu, c, b, d, j), n in sorted(seen.items(), key=str)
    ]
    lines += [
        "",
        f"Commits: {', '.join(commits)}. Runs from {dates[0] if dates else '–'} to "
        f"{dates[-1] if dates else '–'}; {sum(r['wall_s'] for r in runs.all) / 3600:.1f} h of runs in all.",
        "",
    ]
    return lines


def machine_label(r: Run) -> str:
    """The machine a run ran on, in a few words: its GPU, or its CPU's core count."""
    m = r.get("machine", {})
    if m.get("backend") == "gpu":
        return f"{m.get('device', 'unknown')} GPU"
    return f"{m.get('cpus', '?')}-core CPU"


def _main_machine(runs: Iterable[Run]) -> str:
    """The machine most of `runs` ran on: wall times are compared on it alone."""
    counts: dict[str, int] = defaultdict(int)
    for r in runs:
        counts[machine_label(r)] += 1
    return max(sorted(counts), key=counts.__getitem__) if counts else "–"


def kitchen_table(runs: Runs, methods: Sequence[str] = KITCHEN_METHODS) -> list[str]:
    """Per Franka Kitchen task and method: the runs, how many each judge passed (the project's C
    replay of its own scene; the benchmark's rule on its unmodified model), both, where they
    disagree, N̄ over the runs both passed and their wall time on the machine most runs ran on
    (other machines' times are in `kitchen_machine_table`). Empty without kitchen runs."""
    main = _main_machine(r for r in runs.all if r["task"] in KITCHEN_ORDER)
    head = [
        "task",
        "method",
        "runs",
        "own judge",
        "benchmark's judge",
        "both",
        "own ✓ benchmark ×",
        "own × benchmark ✓",
        "N̄ (both ✓)",
        f"wall s (both ✓, {main})",
    ]
    rows = []
    for task in KITCHEN_ORDER:
        for m in methods:
            rs = runs.get(task, m)
            if not rs:
                continue
            bench = [bool(r.get("benchmark_success")) for r in rs]
            own = [bool(r["success"]) for r in rs]
            both = [r for r, a, b in zip(rs, own, bench, strict=True) if a and b]
            rows.append(
                [
                    task,
                    LABEL.get(m, m),
                    str(len(rs)),
                    f"{sum(own)}",
                    f"{sum(bench)}",
                    f"{len(both)}",
                    f"{sum(a and not b for a, b in zip(own, bench, strict=True))}",
                    f"{sum(b and not a for a, b in zip(own, bench, strict=True))}",
                    _mean([r["iterations"] for r in both]),
                    _mean([r["wall_s"] for r in both if machine_label(r) == main]),
                ]
            )
    return _table(head, rows) if rows else []


def kitchen_machine_table(runs: Runs, methods: Sequence[str] = KITCHEN_METHODS) -> list[str]:
    """Per kitchen task and method that ran on more than one machine, per machine: the seeds, the
    runs, both judges' passes and their mean wall and MJX time. Empty if none did."""
    rows = []
    for task in KITCHEN_ORDER:
        for m in methods:
            mine = runs.get(task, m)
            on = sorted({machine_label(r) for r in mine})
            for machine in on if len(on) > 1 else []:
                rs = [r for r in mine if machine_label(r) == machine]
                both = [r for r in rs if r["success"] and r.get("benchmark_success")]
                seeds = ", ".join(str(s) for s in sorted({int(r["seed"]) for r in rs}))
                rows.append(
                    [
                        task,
                        LABEL.get(m, m),
                        machine,
                        seeds,
                        str(len(rs)),
                        str(len(both)),
                        _mean([r["wall_s"] for r in both]),
                        _mean([r["cost"].get("sim_s", math.nan) for r in both]),
                    ]
                )
    head = ["task", "method", "machine", "seeds", "runs", "both ✓", "wall s (both ✓)", "MJX s (both ✓)"]
    return _table(head, rows) if rows else []


def kitchen_seed_table(runs: Runs, methods: Sequence[str] = KITCHEN_METHODS) -> list[str]:
    """Per method and seed, over the kitchen tasks: the scene's judge / the benchmark's passes of
    the seed's runs, so a seed's spread (and a seed still partial) shows. Empty without kitchen runs."""
    kitchen = [r for r in runs.all if r["task"] in KITCHEN_ORDER]
    seeds = sorted({int(r["seed"]) for r in kitchen})
    rows = []
    for m in methods:
        rs = [r for r in kitchen if r["method"] == m]
        if not rs:
            continue
        cells = []
        for seed in seeds:
            mine = [r for r in rs if int(r["seed"]) == seed]
            cells.append(
                f"{sum(bool(r['success']) for r in mine)} / "
                f"{sum(bool(r.get('benchmark_success')) for r in mine)} of {len(mine)}"
                if mine
                else "–"
            )
        rows.append([LABEL.get(m, m), *cells])
    return _table(["method", *(f"seed {s}" for s in seeds)], rows) if rows else []


def summary_table(runs: Runs, methods: Sequence[str], n_targets: int, seeds: int) -> list[str]:
    """Successes / runs per method and task, and how many of the protocol's planned runs ran
    (a method's planned runs: (n_targets + 1) targets x seeds, one seed if deterministic)."""
    head = ["method", *(TASK_LABEL[t] for t in runs.tasks), "all tasks", "runs done / planned"]
    rows = []
    for m in methods:
        per = [runs.get(t, m) for t in runs.tasks]
        done = sum(len(rs) for rs in per)
        if not done:
            continue
        planned = len(runs.tasks) * (n_targets + 1) * (1 if m in DETERMINISTIC else seeds)
        ok = sum(r["success"] for rs in per for r in rs)
        rows.append(
            [
                LABEL.get(m, m),
                *(f"{sum(r['success'] for r in rs)}/{len(rs)}" if rs else "–" for rs in per),
                f"{ok}/{done}",
                f"{done} / {planned}" + ("" if done >= planned else " (partial)"),
            ]
        )
    return _table(head, rows)


def render(runs: Iterable[Run], *, n_targets: int = 20, seeds: int = 5) -> str:
    """The whole results/README.md."""
    r = Runs(runs)
    t1 = ("diff-transfer", "diff-transfer-paper", "maml", "dmp", "direct")
    t2 = ("diff-transfer-paper", "lambda0", "linear")
    every = ("diff-transfer", "diff-transfer-paper", "lambda0", "linear", "direct", "cem", "mppi", "dmp", "maml")
    lines = [
        "# Held-out protocol: results",
        "",
        "Generated by `difftransfer bench paper` from `paper_runs.jsonl` (one JSON line per run); do not edit.",
        f"Per task: {n_targets} target{'s' if n_targets != 1 else ''} drawn uniformly over the task's bounds (the "
        "paper's tasks in x, y and yaw, the kitchen's in all six) with a fixed seed, plus "
        f"the default hard target; stochastic methods with {seeds} seeds, deterministic ones with one. Success and d "
        "come from the C MuJoCo replay of each run's final actions. N counts optimisation-loop iterations: gradient "
        "steps, and for the sampling steps and peers each batched call (one generation).",
        f"{len(r.all)} runs.",
        "",
        "## Summary: successes / runs",
        "",
        "A partial row ran on the protocol's first seeds only (it runs seed by seed over every target).",
        "",
        *summary_table(r, every, n_targets, seeds),
        "## Table 1: Diff-Transfer and the paper's baselines",
        "",
        *method_table(r, t1, _paper_t1),
        "## Table 2: the paper's ablations of its path planning",
        "",
        *method_table(r, t2, _paper_t2),
        "## The default against the sampling peers (same targets and seeds)",
        "",
        "Wall time per solved run is the wall time of all the (target, seed) pairs over the successes among them, "
        "so a failed run's time counts. Wall time, simulated steps (forward + backward control steps), rollouts, "
        "gradient evaluations, batched calls and d are then means over the pairs that both methods solved; each "
        "pair ran back to back in one worker, so both saw the same load.",
        "",
        *peers_table(r),
        "## When the path search pays: split by Direct Transfer's first gradient",
        "",
        *contact_table(r),
        "Split by whether Direct Transfer solved the target:",
        "",
        *direct_outcome_table(r),
        *above_direct(r),
        *failures(r),
        "## Every target: successes / runs (N̄ over successes)",
        "",
        *target_table(r, every),
        *kitchen_section(r),
        "## Where these numbers come from",
        "",
        *machines(r),
    ]
    return "\n".join(lines).rstrip() + "\n"


def judges_table(runs: Runs, methods: Sequence[str] = KITCHEN_METHODS) -> list[str]:
    """Per kitchen task and method, where the judges part: how many of those runs each of the
    scene's changes decides (`kitchen.deciding_change` on the run's recorded judge chain), and
    how many were recorded without it. Empty without a disagreement."""
    causes = [CHANGES[stage] for stage in CHAIN]
    head = ["task", "method", "judges part", *(f"decided by {c}" for c in causes), "not measured"]
    rows = []
    for task in KITCHEN_ORDER:
        for m in methods:
            rs = [
                r
                for r in runs.all
                if r["task"] == task and r["method"] == m and bool(r.get("benchmark_success")) != bool(r["success"])
            ]
            if rs:
                decided = [deciding(r) for r in rs]
                rows.append(
                    [
                        task,
                        LABEL.get(m, m),
                        str(len(rs)),
                        *(str(decided.count(c)) for c in causes),
                        str(sum("judge_chain" not in r for r in rs)),
                    ]
                )
    return _table(head, rows) if rows else []


def kitchen_section(r: Runs) -> list[str]:
    """The Franka Kitchen part of the page (nothing without kitchen runs)."""
    table = kitchen_table(r)
    if not table:
        return []
    return [
        "## Franka Kitchen: the project's judge and the benchmark's",
        "",
        "The kitchen tasks' targets are drawn over all six dimensions of their bounds (same seed, the same "
        "per run as above). Each run is judged twice: by the C replay of the project's own scene (the "
        "benchmark's model with contacts restricted to the gripper and the element), and by the benchmark's "
        "own rule (`OBS_ELEMENT_GOALS`, `BONUS_THRESH`) on a replay in its unmodified `kitchen_env_model.xml`.",
        "",
        *table,
        "By seed, over the four tasks: the scene's judge / the benchmark's, of the seed's runs (a "
        "seed runs target by target over every task, so one with fewer runs than the others is still partial).",
        "",
        *kitchen_seed_table(r),
        *machines_section(r),
        *judges_section(r),
    ]


def machines_section(r: Runs) -> list[str]:
    """The kitchen runs' times on each machine they ran on (nothing if all ran on one)."""
    table = kitchen_machine_table(r)
    if not table:
        return []
    return [
        "### Wall time by machine",
        "",
        "The kitchen rows that ran on more than one machine, by machine, at the seeds listed (the targets "
        "are the same on every machine). *MJX s* is the time inside the method's MJX calls; the wall time "
        "also holds the project's C-engine replays and the rest of the run (not the judge chain's replays). "
        "How many runs shared each machine is in [docs/scale.md](../docs/scale.md#franka-kitchen-on-a-gpu).",
        "",
        *table,
    ]


def judges_section(r: Runs) -> list[str]:
    """Where the kitchen judges part, and the change that decides it (nothing if they agree)."""
    table = judges_table(r)
    if not table:
        return []
    return [
        "### Where the judges part, and why",
        "",
        "Each kitchen run's actions are also replayed (C MuJoCo) with the scene's changes undone one at a "
        "time: the benchmark's 2 ms physics step and 100 solver iterations (*benchmark step*), the hand's "
        "collision meshes for their bounding boxes (*hand meshes*), the own cylinders of the element and its "
        "neighbours for the capsules and boxes MJX needs (*true shapes*), every collision of the benchmark "
        "for the gripper–element pairs (*every contact*: the arm, the other elements), then the benchmark's "
        "own model (*benchmark*: the other elements' joints, *other joints*). A disagreement is decided by the first "
        "of these whose verdict "
        "under the benchmark's rule is the benchmark's; *rule*: the scene's own replay already gives it "
        "under the benchmark's threshold. A run recorded before the *true shapes* stage counts under the "
        "next stage that parts, *every contact* (named so in the list below), unless `bench paper --retrace` "
        "re-ran it and the re-run reproduced it (same N, both verdicts): then the re-run's chain, from "
        "`results/kitchen_traces.jsonl`, stands in the record's.",
        "",
        *table,
        *benchmark_failures(r),
    ]


def benchmark_failures(runs: Runs) -> list[str]:
    """Every kitchen run the benchmark's judge fails, named: its target, both judges' distances,
    the change that decides it and, where its chain records them, the bodies other than its
    element that the robot strikes in the benchmark's replay."""
    failed = [r for r in runs.all if r.get("benchmark") is not None and not r.get("benchmark_success")]
    if not failed:
        return []
    lines = [f"Runs the benchmark's judge fails ({len(failed)}):", ""]
    for task in KITCHEN_ORDER:
        for r in (x for x in failed if x["task"] == task):
            own = f"own {'✓' if r['success'] else '×'} d {r['distance']:.3g} {r['distance_unit']}"
            cause = deciding(r)
            if cause == "every contact" and "true shapes" not in r["judge_chain"]:
                cause += " (or true shapes: not measured then)"
            struck = (r.get("judge_chain") or {}).get("benchmark", {}).get("touched")
            lines.append(
                f"- {task} {r['target']} {LABEL.get(r['method'], r['method'])} seed {r['seed']}: {own}, "
                f"benchmark's distance {r['benchmark_distance']:.3g}"
                + (f", decided by {cause}" if cause else "")
                + (
                    ""
                    if struck is None
                    else f"; in the benchmark's replay the robot strikes "
                    f"{', '.join(f'`{b}`' for b in struck) or 'nothing but its element'}"
                )
            )
    return [*lines, ""]


#: The README's blocks that :func:`fill_readme` writes: marker name -> what goes between the markers.
README_BLOCKS = ("summary", "peers", "kitchen")


def fill_readme(text: str, runs: Iterable[Run], *, n_targets: int = 20, seeds: int = 5) -> str:
    """`text` (the project README) with the block between ``<!-- protocol:NAME -->`` and
    ``<!-- /protocol:NAME -->`` replaced by that table of `runs`, for each name of README_BLOCKS;
    a README without a block's markers is left as it is there."""
    r = Runs(runs)
    every = ("diff-transfer", "diff-transfer-paper", "lambda0", "linear", "direct", "cem", "mppi", "dmp", "maml")
    tables = {
        "summary": summary_table(r, every, n_targets, seeds),
        "peers": peers_table(r),
        "kitchen": [*kitchen_table(r), *kitchen_machine_table(r), *judges_table(r)],
    }
    for name in README_BLOCKS:
        start, end = f"<!-- protocol:{name} -->", f"<!-- /protocol:{name} -->"
        if start in text and end in text:
            head, rest = text.split(start, 1)
            _, tail = rest.split(end, 1)
            text = head + start + "\n" + "\n".join(tables[name]) + "\n" + end + tail  # a blank line ends the table
    return text
