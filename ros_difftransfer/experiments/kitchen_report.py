"""The Franka Kitchen sections of the protocol's report: both judges per task and method, the
machines the runs came from, the seeds, where the judges part and what decides it."""

from __future__ import annotations

import math
from collections.abc import Sequence

from ros_difftransfer.engine.judge import CHAIN, CHANGES
from ros_difftransfer.experiments.records import deciding
from ros_difftransfer.experiments.tables import (
    LABEL,
    Runs,
    arm_state_cell,
    limits_cell,
    machine_label,
    main_machine,
    mean_cell,
    table,
)
from ros_difftransfer.tasks import KITCHEN_SHAPE_TASKS, KITCHEN_TASKS

KITCHEN_METHODS = ("diff-transfer", "diff-transfer-paper", "direct", "dmp", "cem", "mppi")
#: The rows: the pose tasks, then the kitchen shape tasks (both judged by the benchmark too).
KITCHEN_ROWS = KITCHEN_TASKS + KITCHEN_SHAPE_TASKS


def kitchen_table(runs: Runs, methods: Sequence[str] = KITCHEN_METHODS) -> list[str]:
    """Per Franka Kitchen task and method: the runs, how many each judge passed (the project's C
    replay of its own scene; the benchmark's rule on its unmodified model), both, where they
    disagree, N̄ over the runs both passed and their wall time on the machine most runs ran on
    (other machines' times are in `kitchen_machine_table`), and how near the robot's limits the
    runs' commanded motions come and the simulated arm's joints (fingers apart: runs recorded
    before the split read them with the arm and are left out of that column). Empty without
    kitchen runs."""
    main = main_machine(r for r in runs.all if r["task"] in KITCHEN_ROWS)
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
        "limits v / a (max)",
        "arm state v / a (max)",
    ]
    rows = []
    for task in KITCHEN_ROWS:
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
                    mean_cell([r["iterations"] for r in both]),
                    mean_cell([r["wall_s"] for r in both if machine_label(r) == main]),
                    limits_cell(rs),
                    arm_state_cell(r for r in rs if "finger_velocity" in (r.get("limits") or {})),
                ]
            )
    return table(head, rows) if rows else []


def kitchen_machine_table(runs: Runs, methods: Sequence[str] = KITCHEN_METHODS) -> list[str]:
    """Per kitchen task and method that ran on more than one machine, per machine: the seeds, the
    runs, both judges' passes and their mean wall and MJX time. Empty if none did."""
    rows = []
    for task in KITCHEN_ROWS:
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
                        mean_cell([r["wall_s"] for r in both]),
                        mean_cell([r["cost"].get("sim_s", math.nan) for r in both]),
                    ]
                )
    head = ["task", "method", "machine", "seeds", "runs", "both ✓", "wall s (both ✓)", "MJX s (both ✓)"]
    return table(head, rows) if rows else []


def kitchen_seed_table(runs: Runs, methods: Sequence[str] = KITCHEN_METHODS) -> list[str]:
    """Per method and seed, over the kitchen tasks: the scene's judge / the benchmark's passes of
    the seed's runs, so a seed's spread (and a seed still partial) shows. Empty without kitchen runs."""
    kitchen = [r for r in runs.all if r["task"] in KITCHEN_ROWS]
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
    return table(["method", *(f"seed {s}" for s in seeds)], rows) if rows else []


def judges_table(runs: Runs, methods: Sequence[str] = KITCHEN_METHODS) -> list[str]:
    """Per kitchen task and method, where the judges part: how many of those runs each of the
    scene's changes decides (`judge.deciding_change` on the run's recorded judge chain), and
    how many were recorded without it. Empty without a disagreement."""
    causes = [CHANGES[stage] for stage in CHAIN]
    head = ["task", "method", "judges part", *(f"decided by {c}" for c in causes), "not measured"]
    rows = []
    for task in KITCHEN_ROWS:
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
    return table(head, rows) if rows else []


def section(title: str, text: str, rows: list[str], *after: list[str]) -> list[str]:
    """A section of the page: its heading, its text, its table `rows` and what comes `after`;
    nothing when the table is empty (no such runs)."""
    return [title, "", text, "", *rows, *(line for part in after for line in part)] if rows else []


def kitchen_section(r: Runs) -> list[str]:
    """The Franka Kitchen part of the page (nothing without kitchen runs): both judges per task and
    method, by seed, the times on each machine (if more than one) and where the judges part (if
    they do)."""
    machines = section(
        "### Wall time by machine",
        "The kitchen rows that ran on more than one machine, by machine, at the seeds listed (the targets "
        "are the same on every machine). *MJX s* is the time inside the method's MJX calls; the wall time "
        "also holds the project's C-engine replays and the rest of the run (not the judge chain's replays). "
        "How many runs shared each machine is in [docs/scale.md](../docs/scale.md#franka-kitchen-on-a-gpu).",
        kitchen_machine_table(r),
    )
    judges = section(
        "### Where the judges part, and why",
        "Each kitchen run's actions are also replayed (C MuJoCo) with the scene's changes undone one at a "
        "time: the benchmark's 100 solver iterations (*solver iterations*), then its 2 ms physics step "
        "(*benchmark step*), the hand's "
        "collision meshes for their bounding boxes (*hand meshes*), the own cylinders of the element and its "
        "neighbours for the capsules and boxes MJX needs (*true shapes*), every collision of the benchmark "
        "for the gripper–element pairs (*every contact*: the arm, the other elements), then the benchmark's "
        "own model (*benchmark*: the other elements' joints, *other joints*). A disagreement is decided by the first "
        "of these whose verdict "
        "under the benchmark's rule is the benchmark's; *rule*: the scene's own replay already gives it "
        "under the benchmark's threshold. A run recorded before the *solver iterations* stage counts "
        "under *benchmark step*, which then undid both; one recorded before the *true shapes* stage under the "
        "next stage that parts, *every contact* (named so in the list below), unless `bench paper --retrace` "
        "re-ran it and the re-run reproduced it (same N, both verdicts): then the re-run's chain, from "
        "`results/kitchen_traces.jsonl`, stands in the record's.",
        judges_table(r),
        benchmark_failures(r),
    )
    by_seed = [
        "By seed, over the kitchen tasks: the scene's judge / the benchmark's, of the seed's runs (a "
        "seed runs target by target over every task, so one with fewer runs than the others is still partial).",
        "",
        *kitchen_seed_table(r),
    ]
    return section(
        "## Franka Kitchen: the project's judge and the benchmark's",
        "The kitchen tasks' targets are drawn over their bounds in the dimensions each varies (same seed, the "
        "same per run as above); kitchen_microwave_handle's over its handle's shape bound, at Δs = 0, both "
        "judges replaying on the moved handle. Each run is judged twice: by the C replay of the project's own "
        "scene (the benchmark's model with contacts restricted to the gripper and the element), and by the benchmark's "
        "own rule (`OBS_ELEMENT_GOALS`, `BONUS_THRESH`) on a replay in its unmodified `kitchen_env_model.xml`.",
        kitchen_table(r),
        by_seed,
        machines,
        judges,
    )


def benchmark_failures(runs: Runs) -> list[str]:
    """Every kitchen run the benchmark's judge fails, named: its target, both judges' distances,
    the change that decides it and, where its chain records them, the bodies other than its
    element that the robot strikes in the benchmark's replay."""
    failed = [r for r in runs.all if r.get("benchmark") is not None and not r.get("benchmark_success")]
    if not failed:
        return []
    lines = [f"Runs the benchmark's judge fails ({len(failed)}):", ""]
    for task in KITCHEN_ROWS:
        for r in (x for x in failed if x["task"] == task):
            own = f"own {'✓' if r['success'] else '×'} d {r['distance']:.3g} {r['distance_unit']}"
            cause = deciding(r)
            if cause == "every contact" and "true shapes" not in r["judge_chain"]:
                cause += " (or true shapes: not measured then)"
            if cause == "benchmark step" and "solver iterations" not in r["judge_chain"]:
                cause += " (or solver iterations: not measured then)"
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
