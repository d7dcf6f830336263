"""`difftransfer tasks` and `demos`: the tasks and their source demonstrations."""

from __future__ import annotations

import argparse
import json
from typing import Any

from ros_difftransfer.cli.common import task_files_option
from ros_difftransfer.tasks import KITCHEN_TASKS, TASK_NAMES


def cmd_tasks(args: argparse.Namespace) -> int:
    from ros_difftransfer.tasks import TASKS, describe, get_task

    if args.reach_bounds:
        from ros_difftransfer import kitchen

        task = get_task(args.reach_bounds)
        factor = kitchen.reach_bounds(task, report=lambda f, c, why: print(
            f"f = {f:g}: {' '.join(f'{v:.3g}' for v in c)}: {why}", flush=True))
        print(f"{task.name}: the robot reaches the handle at every corner of ±{factor:g} x "
              f"({' '.join(f'{v:.3g}' for v in kitchen.REACH_HALF)}); the task file's bounds: "
              f"{' '.join(f'{v:.3g}' for v in task.bounds_high)}")
        return 0
    for task in TASKS.values():
        row = describe(task)
        if args.json:
            print(json.dumps(row))
        else:
            judge = f", judged also by {row['benchmark']['suite']}'s '{row['benchmark']['element']}'" \
                if row["benchmark"] else ""
            print(f"{task.name:22s} {task.description}\n{'':22s} robot {task.robot.name}, "
                  f"{len(task.robot.joints)} actuators, T = {task.steps} x {row['control_dt']:g} s{judge}; bounds "
                  + " ".join(f"{k} [{lo:.3g}, {hi:.3g}]" for k, (lo, hi) in row["bounds"].items()))
    return 0


def cmd_demos(args: argparse.Namespace) -> int:
    from ros_difftransfer.demos import generate_demos

    names = (args.task or []) + [t.name for t in args.loaded_tasks]
    for name, dist, ok, path in generate_demos(names or list(TASK_NAMES), force=args.force):
        print(f"{name}: d = {dist:.4g} at Δs = 0, success {ok} -> {path}")
    return 0


def add_tasks(sub: Any) -> None:
    s = sub.add_parser("tasks", help="list the tasks: description, bounds, whether a benchmark judges them")
    s.add_argument("--json", action="store_true", help="one JSON object a line per task")
    s.add_argument("--reach-bounds", metavar="TASK", choices=KITCHEN_TASKS, default=None,
                   help="instead, the reachability check that chose a kitchen task's bounds (minutes)")
    task_files_option(s, "also list the task in this YAML file")
    s.set_defaults(fn=cmd_tasks)


def add_demos(sub: Any) -> None:
    s = sub.add_parser("demos", help="regenerate the source demonstrations under bags/")
    s.add_argument("--task", action="append", choices=TASK_NAMES)
    s.add_argument("--force", action="store_true", help="replace existing demonstration bags")
    task_files_option(s, "also make the demonstration of the task in this YAML file")
    s.set_defaults(fn=cmd_demos)
