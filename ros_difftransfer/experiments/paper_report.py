"""The paper tasks' sections of the protocol's report: the paper's two tables beside ours, the
sampling peers, when the path search pays, every target, the failures and the summary."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from ros_difftransfer.experiments.tables import (
    DETERMINISTIC,
    LABEL,
    STATS_HEAD,
    Run,
    Runs,
    limits_cell,
    mean_cell,
    per_solved,
    row_stats,
    sim_steps,
    table,
    tick,
)
from ros_difftransfer.tasks import get_task

#: The paper's Table 1, a row per task as the paper prints it: Diff-Transfer (N̄, σ_N, d̄, σ_d);
#: MAML and DMG (d, success); Direct (N, d, success).
PAPER_T1: dict[str, tuple[tuple[str, str, str, str], tuple[str, bool], tuple[str, bool], tuple[str, str, bool]]] = {
    "change_clock": (("55.6", "61.1", "3.72", "1.38"), ("10.27", False), ("27.46", False), ("1000+", "19.66", False)),
    "close_grill": (("66.4", "11.5", "1.80", "0.55"), ("18.54", False), ("56.71", False), ("1000+", "8.53", False)),
    "open_door": (("57.8", "38.2", "0.64", "0.43"), ("9.20", False), ("41.91", False), ("255", "1.40", True)),
    "open_drawer": (("123.8", "103.9", "0.06", "0.00"), ("0.08", False), ("0.18", False), ("1000+", "0.12", False)),
}


#: The paper's Table 2: λ_t = 0 (N̄, σ_N, d̄, σ_d) and Linear Interpolation (N, success, d).
PAPER_T2 = {
    "change_clock": {"lambda0": ("51.0", "28.7", "3.23", "1.70"), "linear": ("68.0", True, "5.43")},
    "close_grill": {"lambda0": ("96.6", "28.4", "2.45", "0.55"), "linear": ("157.0", True, "3.36")},
    "open_door": {"lambda0": ("185.4", "118.3", "2.78", "2.16"), "linear": ("113.0", True, "4.11")},
    "open_drawer": {"lambda0": ("527.0", "712.0", "0.06", "0.00"), "linear": ("309.0", False, "0.38")},
}


def paper_t1(task: str, method: str) -> str:
    """The paper's Table 1 cell of `method` on `task` ("" for a method it does not have)."""
    diff, maml, dmp, direct = PAPER_T1[task]
    if method in ("diff-transfer", "diff-transfer-paper"):
        n, sn, d, sd = diff
        return f"N̄ {n} ± {sn}, d̄ {d} ± {sd}, 5/5"
    if method in ("maml", "dmp"):
        d, ok = maml if method == "maml" else dmp
        return f"d {d}, {tick(ok)}"
    if method == "direct":
        n, d, ok = direct
        return f"N {n}, d {d}, {tick(ok)}"
    return ""


def paper_t2(task: str, method: str) -> str:
    if method == "diff-transfer-paper":
        return paper_t1(task, method)
    p = PAPER_T2[task][method]
    if method == "lambda0":
        return f"N̄ {p[0]} ± {p[1]}, d̄ {p[2]} ± {p[3]}, 5/5"
    return f"N {p[0]}, d {p[2]}, {tick(p[1])}"


def method_table(runs: Runs, methods: Sequence[str], paper: Callable[[str, str], str] | None) -> list[str]:
    """One row per task and method: success, N̄ and d̄ over successes and over all runs, wall time,
    and how near the robot's velocity and acceleration limits its runs' motions come."""
    head = ["task", "method", *STATS_HEAD, "wall s (mean)", "limits v / a (max)"] + (["the paper"] if paper else [])
    rows = []
    for task in runs.tasks:
        for m in methods:
            rs = runs.get(task, m)
            if not rs:
                continue
            row = [
                get_task(task).label,
                LABEL.get(m, m),
                *row_stats(rs, runs.unit(task)),
                mean_cell(r["wall_s"] for r in rs),
                limits_cell(rs),
            ]
            if m == "maml":
                row[5] += f" (+ {mean_cell((r.get('iterations_offline', 0) for r in rs), '{:.0f}')} meta-training)"
            rows.append(row + ([paper(task, m)] if paper else []))
    return table(head, rows)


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
                return f"{mean_cell((f(mine[k]) for k in both), fmt)} / {mean_cell((f(theirs[k]) for k in both), fmt)}"

            unit = runs.unit(task)
            digits = "{:.2f}" if unit == "deg" else "{:.4f}"
            rows.append(
                [
                    get_task(task).label,
                    LABEL[peer],
                    f"{sum(mine[k]['success'] for k in pairs)}/{len(pairs)} / "
                    f"{sum(theirs[k]['success'] for k in pairs)}/{len(pairs)}",
                    f"{per_solved([mine[k] for k in pairs])} / {per_solved([theirs[k] for k in pairs])}",
                    str(len(both)),
                    pair(lambda r: r["wall_s"], "{:.2f}"),
                    pair(sim_steps, "{:.0f}"),
                    pair(lambda r: r["cost"]["rollouts"], "{:.0f}"),
                    pair(lambda r: r["cost"]["gradient_evals"], "{:.0f}"),
                    pair(lambda r: r["cost"]["batched_calls"], "{:.0f}"),
                    pair(lambda r: r["distance"], digits),
                    ", ".join(missed) or "none",
                ]
            )
    return table(head, rows)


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
                cells.append(f"{len(ok)}/{len(rs)}, {mean_cell(r['iterations'] for r in ok)}" if rs else "–")
            rows.append([get_task(task).label, label, str(len(ids)), *cells])
    return table(head, rows)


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
                mean = mean_cell(r["iterations"] for r in ok)
                above.append(f"{get_task(task).label} {d['target']} ({mean} against {d['iterations']})")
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
                cells.append(
                    f"{len(ok)}/{len(rs)} ({mean_cell((r['iterations'] for r in ok), '{:.0f}')})" if rs else "–"
                )
            rows.append(
                [
                    get_task(task).label,
                    t,
                    f"{100 * delta[0]:.1f}, {100 * delta[1]:.1f}, {math.degrees(delta[5]):.1f}",
                    *cells,
                ]
            )
    return table(head, rows)


def failures(runs: Runs, method: str = "diff-transfer") -> list[str]:
    """Every failed run of `method`, with the reason it ended."""
    bad = [r for r in runs.all if r["method"] == method and not r["success"]]
    if not bad:
        return [f"Every run of {LABEL[method]} succeeded.", ""]
    lines = [f"Failed runs of {LABEL[method]} ({len(bad)}):", ""]
    lines += [
        f"- {get_task(r['task']).label} {r['target']} seed {r['seed']}: {r['reason']}, "
        f"d {r['distance']:.3g} {r['distance_unit']}, N {r['iterations']}"
        for r in sorted(bad, key=lambda r: (r["task"], r["target"]))
    ]
    return lines + [""]


def summary_table(runs: Runs, methods: Sequence[str], n_targets: int, seeds: int) -> list[str]:
    """Successes / runs per method and task, and how many of the protocol's planned runs ran
    (a method's planned runs: (n_targets + 1) targets x seeds, one seed if deterministic)."""
    head = ["method", *(get_task(t).label for t in runs.tasks), "all tasks", "runs done / planned"]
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
    return table(head, rows)
