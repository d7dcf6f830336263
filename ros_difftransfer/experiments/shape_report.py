"""The object-shape rows of the protocol's report: per shape task and method, the runs, their
successes (the C replay on the target object's exact model), N̄ and wall per solved run, and
how near the robot's limits the motions come."""

from __future__ import annotations

from collections.abc import Sequence

from ros_difftransfer.experiments.tables import (
    LABEL,
    Runs,
    limits_cell,
    machine_label,
    main_machine,
    mean_cell,
    per_solved,
    table,
)
from ros_difftransfer.tasks import SHAPE_TASKS

SHAPE_METHODS = ("diff-transfer", "direct", "dmp", "cem", "mppi")


def shape_table(runs: Runs, methods: Sequence[str] = SHAPE_METHODS) -> list[str]:
    """A row per shape task and method with runs: successes / runs, N̄ over the successes, the
    wall time of all its runs over its successes (a failure's time counts) on the machine most
    shape runs ran on, and the limits column. Empty without shape runs."""
    shaped = [r for r in runs.all if r["task"] in SHAPE_TASKS]
    if not shaped:
        return []
    main = main_machine(shaped)
    head = ["task", "method", "success", "targets", "N̄ (successes)", f"wall s per solved run ({main})", "limits v / a"]
    rows = []
    for task in SHAPE_TASKS:
        for m in methods:
            rs = runs.get(task, m)
            if not rs:
                continue
            ok = [r for r in rs if r["success"]]
            rows.append(
                [
                    task,
                    LABEL.get(m, m),
                    f"{len(ok)}/{len(rs)}",
                    str(len({r["target"] for r in rs})),
                    mean_cell([r["iterations"] for r in ok]),
                    per_solved([r for r in rs if machine_label(r) == main], digits=1),
                    limits_cell(rs),
                ]
            )
    return table(head, rows)


def shape_section(runs: Runs) -> list[str]:
    """results/README.md's section on the shape tasks; empty without shape runs."""
    rows = shape_table(runs)
    if not rows:
        return []
    return [
        "## Object shape transfer",
        "",
        "The shape tasks' targets are drawn uniformly over their shape bounds with the protocol's seed (their "
        "Δs stays 0 but in open_drawer_handle_pose, whose x, y and yaw are drawn too), plus the hard target; "
        "a run succeeds when the C MuJoCo replay of its final actions on "
        "the target object's exact model does.",
        "",
        *rows,
    ]
