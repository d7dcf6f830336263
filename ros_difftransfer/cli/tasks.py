"""`difftransfer tasks` and `demos`: the tasks and their source demonstrations (built in, or imported
from a recording)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from ros_difftransfer.cli.common import task_choice, task_files_option, task_of
from ros_difftransfer.tasks import DELTA_NAMES, KITCHEN_TASKS, TASK_NAMES, TASKS, Task, get_task


def describe(task: Task) -> dict[str, Any]:
    """What `difftransfer tasks` lists of a task: description, robot, control step, what Δs moves
    (`moves`: "object", its base body; or "robot", its mount: a docking error) and which body,
    bounds (Δs names, metres and radians), which dimensions random targets vary, its benchmark
    judge, and its shape parameters (`shape`: by name, unit, bounds, description, hard target
    and effects; empty for a pose-only task). `hard_target` is Δs, then the shape's values."""
    from ros_difftransfer.engine.scene import control_dt  # MuJoCo: only for the commands that list tasks

    low, high = (b[:6] for b in task.bounds)  # Δs's; the shape's bounds are under `shape`
    return {
        "name": task.name,
        "description": task.description,
        "robot": task.robot.name,
        "joints": task.joint_names,
        "steps": task.steps,
        "control_dt": control_dt(task),
        "object_joint": task.object_joint,
        "unit": task.unit,
        "goal": task.goal,
        "success_threshold": task.success_threshold,
        "moves": "robot" if task.moves_robot else "object",
        "base_body": task.base_body,
        "bounds": {n: (float(lo), float(hi)) for n, lo, hi in zip(DELTA_NAMES, low, high, strict=True)},
        "vary": [DELTA_NAMES[i] for i in task.vary],
        "hard_target": list(task.hard_target),
        "budget": task.budget or None,
        "benchmark": {"suite": "franka_kitchen", "element": task.benchmark} if task.benchmark else None,
        "task_file": str(task.task_file) if task.task_file else None,
        "shape": {
            p.name: {
                "unit": p.unit,
                "bounds": (p.low, p.high),
                "description": p.description,
                "hard_target": p.hard_target,
                "effects": [{e.kind: e.name, e.field: list(e.coefficients)} for e in p.effects],
            }
            for p in task.shape
        },
    }


def cmd_tasks(args: argparse.Namespace) -> int:
    if args.ready_posture:
        from ros_difftransfer.engine.reach import REACH_HALF, corners
        from ros_difftransfer.engine.ready import ready_posture

        task = get_task(args.ready_posture)
        q, travel = ready_posture(task, margin=args.margin, deltas=corners(-REACH_HALF, REACH_HALF))
        print(f"{task.name}: ready: [{', '.join(f'{v:.3f}' for v in q[:7])}]   # travel {travel:.3f} rad")
        return 0
    if args.reach_bounds:
        from ros_difftransfer.engine.reach import REACH_HALF, reach_bounds

        task = get_task(args.reach_bounds)
        factor = reach_bounds(
            task, report=lambda f, c, why: print(f"f = {f:g}: {' '.join(f'{v:.3g}' for v in c)}: {why}", flush=True)
        )
        print(
            f"{task.name}: the robot reaches the handle at every corner of ±{factor:g} x "
            f"({' '.join(f'{v:.3g}' for v in REACH_HALF)}); the task file's bounds: "
            f"{' '.join(f'{v:.3g}' for v in task.bounds_high)}"
        )
        return 0
    for task in TASKS.values():
        row = describe(task)
        if args.json:
            print(json.dumps(row))
        else:
            judge = (
                f", judged also by {row['benchmark']['suite']}'s '{row['benchmark']['element']}'"
                if row["benchmark"]
                else ""
            )
            print(
                f"{task.name:22s} {task.description}\n{'':22s} robot {task.robot.name}, "
                f"{len(task.robot.joints)} actuators, T = {task.steps} x {row['control_dt']:g} s{judge}; "
                f"Δs moves the {'robot (its docking error)' if task.moves_robot else 'object'}; bounds "
                + " ".join(f"{k} [{lo:.3g}, {hi:.3g}]" for k, (lo, hi) in row["bounds"].items())
            )
            for name, p in row["shape"].items():
                low, high = p["bounds"]
                print(f"{'':22s} shape {name} [{low:.3g}, {high:.3g}] {p['unit']}: {p['description']}")
    return 0


def cmd_demos(args: argparse.Namespace) -> int:
    from ros_difftransfer.engine.demos import generate_demos

    tasks = [get_task(n) for n in args.task or []] + list(args.loaded_tasks)
    for name, dist, ok, path in generate_demos(tasks or [get_task(n) for n in TASK_NAMES], force=args.force):
        print(f"{name}: d = {dist:.4g} at Δs = 0, success {ok} -> {path}")
    return 0


def add_tasks(sub: Any) -> None:
    s = sub.add_parser("tasks", help="list the tasks: description, bounds, whether a benchmark judges them")
    s.add_argument("--json", action="store_true", help="one JSON object a line per task")
    s.add_argument(
        "--reach-bounds",
        metavar="TASK",
        choices=KITCHEN_TASKS,
        default=None,
        help="instead, the reachability check that chose a kitchen task's bounds (minutes)",
    )
    s.add_argument(
        "--ready-posture",
        metavar="TASK",
        choices=KITCHEN_TASKS,
        default=None,
        help="instead, search the ready posture of a kitchen task's grasp (its task file's grasp.ready), "
        "its move from the start clear at every corner of the reach box (minutes)",
    )
    s.add_argument(
        "--margin", type=float, default=0.3, help="rad the ready posture keeps from the joint limits (default 0.3)"
    )
    task_files_option(s, "also list the task in this YAML file")
    s.set_defaults(fn=cmd_tasks)


def cmd_demos_import(args: argparse.Namespace) -> int:
    from ros_difftransfer.engine import demo_import

    task = get_task(task_of(args))
    path = demo_import.demo_path(task, args.out)
    demo_import.check_writable(path, args.force)
    demo = demo_import.import_demo(
        args.bag,
        task,
        topic=args.topic,
        joint_map=demo_import.parse_joint_map(args.joint_map, task.joint_names),
        start=args.start,
        end=args.end,
    )
    if demo.held_steps:
        print(
            f"{task.name}: the recording ends {demo.held_steps} control steps before the horizon; "
            "its last posture is held for them",
            file=sys.stderr,
        )
    if not demo.completes and args.force:
        print(
            f"{task.name}: warning: the recording does not complete the task: {demo.failure()}; "
            "written anyway (--force)",
            file=sys.stderr,
        )
    print(demo.summary(demo_import.save_imported(demo, path, force=args.force)))
    return 0


def add_demos(sub: Any) -> None:
    s = sub.add_parser(
        "demos", help="regenerate the source demonstrations under bags/, or import one (demos import BAG)"
    )
    s.add_argument("--task", action="append", choices=TASK_NAMES)
    s.add_argument("--force", action="store_true", help="replace existing demonstration bags")
    task_files_option(s, "also make the demonstration of the task in this YAML file")
    s.set_defaults(fn=cmd_demos)
    which = s.add_subparsers(dest="demos_command", metavar="{import}", required=False)
    i = which.add_parser(
        "import",
        help="a task's demonstration from a recorded sensor_msgs/JointState bag "
        "(ros2 bag record /joint_states), checked by a C replay",
        description="Make a task's source demonstration from a rosbag2 bag (MCAP or sqlite3) "
        "of sensor_msgs/JointState: joints mapped by name, resampled to the task's "
        "control step, replayed from home at Δs = 0 (docs/demonstrations.md).",
    )
    i.add_argument("bag", type=Path, help="the recorded bag (a directory, or an .mcap file)")
    task_choice(i, "make the demonstration of")
    i.add_argument("--topic", default="/joint_states", help="the JointState topic (default: /joint_states)")
    i.add_argument(
        "--joint-map",
        action="append",
        default=[],
        metavar="RECORDED:MODEL,...",
        help="recorded joint names -> the task's, where they differ (e.g. fr3_joint1:panda_joint1,...)",
    )
    i.add_argument(
        "--start",
        type=float,
        default=0.0,
        metavar="S",
        help="seconds after the first message where the demonstration starts (default 0)",
    )
    i.add_argument(
        "--end",
        type=float,
        default=None,
        metavar="E",
        help="seconds after the first message where it ends (default: the last message)",
    )
    i.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="write DIR/<task>_source instead of the task's own demonstration bag",
    )
    i.add_argument(
        "--force",
        action="store_true",
        help="replace an existing bag, and write a demonstration that does not complete the task",
    )
    i.set_defaults(fn=cmd_demos_import)
