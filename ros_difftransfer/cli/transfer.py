"""`difftransfer transfer` and `transfer-many`: one target or many, in this process or through the nodes."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ros_difftransfer.cli.common import UserError, print_json, task_choice, task_of
from ros_difftransfer.cli.library import add_library_options, run_library
from ros_difftransfer.tasks import DEG, shape_point


def print_result(r: dict[str, Any]) -> None:
    d = r["delta_target"]
    print(f"task {r['task']}  method {r['method']}  seed {r['seed']}")
    print(
        f"  Δs_target  x {d[0]:+.3f} m  y {d[1]:+.3f} m  z {d[2]:+.3f} m  "
        f"roll {d[3] / DEG:+.1f}°  pitch {d[4] / DEG:+.1f}°  yaw {d[5] / DEG:+.1f}°"
    )
    if r.get("shape"):
        print("  shape      " + "  ".join(f"{k} {v:+.3f} m" for k, v in r["shape"].items()))
    print(f"  success    {r['success']}   ({r.get('reason', '')})")
    print(f"  d          {r['distance']:.4g} {r['distance_unit']} (C MuJoCo replay)")
    print(
        f"  N          {r['iterations']} iterations (gradient steps and sampling generations) over "
        f"{len(r.get('path', []))} attempts, "
        f"{r.get('subtasks', 0)} sub-tasks"
    )
    print(f"  wall       {r['wall_s']:.1f} s")
    start, library = r.get("start") or {"from": "source"}, r.get("library")
    if start["from"] == "library":
        answer = ", its actions the answer" if start.get("answered") else ""
        print(
            f"  start      library entry {start['entry']} at scaled distance {start['distance']:.3g} from the target"
            + answer
        )
    else:
        print(f"  start      {start['from']}")
    if library:
        added = f" (added as entry {library['added']})" if library.get("added") is not None else ""
        print(
            f"  library    {library['path']}{added}"
            + (f"  unusable: {library['error']}" if library.get("error") else "")
        )
    print(f"  bag        {r['bag']}")


def _planner_budget(timeout: float = 3.0) -> int | None:
    """The running planner's `budget` parameter (its iterations per run), None when it does not answer."""
    from rcl_interfaces.srv import GetParameters

    from ros_difftransfer.nodes.client import call_service, ros_node
    from ros_difftransfer.nodes.spec import PLANNER

    with ros_node("difftransfer_cli") as (node, executor):
        response = call_service(
            node,
            executor,
            GetParameters,
            f"/{PLANNER.name}/get_parameters",
            GetParameters.Request(names=["budget"]),
            timeout,
            timeout,
        )
    if response is None or not response.values:
        return None
    return int(response.values[0].integer_value) or None


def cmd_transfer(args: argparse.Namespace) -> int:
    out = run_one(args)
    print_json(out) if args.json else print_result(out)
    return 0 if out["success"] else 1


def run_one(args: argparse.Namespace) -> dict[str, Any]:
    """Run `transfer` (in this process or through the nodes), its progress on stderr; its JSON."""
    from ros_difftransfer.search.config import PathSearchConfig
    from ros_difftransfer.tasks import get_task, validate_delta
    from ros_difftransfer.views.progress import HopProgress

    task = get_task(task_of(args))
    pose = _pose_of(args, task)
    if pose is not None:
        from ros_difftransfer.engine.scene import scene_facts
        from ros_difftransfer.tasks.pose import task_delta_of_pose

        world = scene_facts(task).base_pose0
        delta = task_delta_of_pose(task, world, *pose, fields=("--frame", "--pose X Y Z", "--pose QX QY QZ QW"))
    else:
        delta = getattr(args, "delta", None)
        if delta is None:
            delta = task.hard_target if getattr(args, "shape", None) is None else [0.0] * 6
        delta = validate_delta(task, delta)
    if getattr(args, "shape", None) is not None:
        delta = validate_delta(task, [*delta[:6], *shape_of(args.shape, task)])
    overrides: dict[str, Any] = {}
    if args.budget:
        overrides["budget"] = args.budget
    library = run_library(args, "transfer")
    if args.via_ros:
        from ros_difftransfer.nodes.client import transfer_via_ros

        budget = args.budget or (None if args.json else _planner_budget())
        with HopProgress(task, delta, budget, enabled=not args.json) as progress:
            out = transfer_via_ros(
                task.name,
                delta.tolist(),
                args.method,
                args.seed,
                args.budget or 0,
                str(args.source.resolve()) if args.source else "",
                timeout=args.timeout,
                use_action=True,
                on_hop=progress.on_feedback,
                pose=pose,
                shape=dict(zip(task.shape_names, map(float, delta[6:]), strict=True)) or None,
            )
    else:
        from ros_difftransfer.transfer.run import run_transfer

        config = PathSearchConfig(**overrides)
        with HopProgress(task, delta, config.budget, enabled=not args.json) as progress:
            result = run_transfer(
                task,
                delta,
                method=args.method,
                seed=args.seed,
                config=config,
                source_bag=args.source,
                out_dir=args.out,
                on_hop=progress.on_hop,
                library=library,
            )
        out = result.to_json()
    if pose is not None:
        out["target_pose"] = {"frame": pose[0], "position": pose[1], "orientation": pose[2]}
    return out


def shape_of(pairs: list[str], task: Any) -> list[float]:
    """`--shape NAME=VALUE ...` as σ, one value per shape parameter of the task (0 for those not
    named); a malformed pair, an unknown or repeated name, a value out of its bounds is a
    UserError naming it (the checks are `shape_point`'s, a request's shape fields' too)."""
    names: list[str] = []
    values: list[float] = []
    for pair in pairs:
        name, eq, text = pair.partition("=")
        if not eq:
            raise UserError(f"difftransfer transfer: --shape: {pair!r} is not NAME=VALUE")
        try:
            values.append(float(text))
        except ValueError:
            raise UserError(f"difftransfer transfer: --shape: {name}={text!r} is not a number (metres)") from None
        names.append(name)
    try:
        return shape_point(task, names, values).tolist()
    except ValueError as exc:
        raise UserError(f"difftransfer transfer: --shape: {exc}") from None


def _pose_of(args: argparse.Namespace, task: Any) -> tuple[str, list[float], list[float]] | None:
    """`--pose X Y Z QX QY QZ QW [--frame F]` as (frame, position, orientation); None without --pose."""
    if getattr(args, "pose", None) is None:
        if getattr(args, "frame", None) is not None:
            raise UserError("difftransfer transfer: --frame names the frame of --pose; give --pose too")
        return None
    return (task.ros.frame if args.frame is None else args.frame), list(args.pose[:3]), list(args.pose[3:])


def _many_targets(args: argparse.Namespace, task: Any) -> tuple[list[Any], list[str], list[str]]:
    """transfer-many's targets (--targets FILE or --random N), a label per target, and the bad rows."""
    from ros_difftransfer.tasks import random_targets
    from ros_difftransfer.transfer.targets import read_targets

    if args.targets is not None:
        rows = read_targets(args.targets, task)
        return rows.targets, [f"line {n}" for n in rows.lines], rows.problems
    targets = list(random_targets(task, args.random, args.seed))
    return targets, [f"random {i}" for i in range(len(targets))], []


def cmd_transfer_many(args: argparse.Namespace) -> int:
    """Many targets at once: one JSON line per target (``transfer --json``'s object) with --json,
    else a line per finished target under a bar; bad rows of --targets reported by line, skipped."""
    from ros_difftransfer.search.config import PathSearchConfig
    from ros_difftransfer.tasks import get_task
    from ros_difftransfer.views.progress import RunsProgress

    task = get_task(task_of(args))
    targets, labels, problems = _many_targets(args, task)
    for problem in problems:
        print(f"difftransfer: {problem} (skipped)", file=sys.stderr, flush=True)
    if not targets:
        raise UserError(f"difftransfer transfer-many: no target to run ({len(problems)} bad rows)")
    overrides: dict[str, Any] = {}
    if args.budget:
        overrides["budget"] = args.budget
    if args.parallel_candidates:
        overrides["parallel_candidates"] = args.parallel_candidates
    library = run_library(args, "transfer-many")
    failed = 0

    with RunsProgress(len(targets), f"{task.name} x {len(targets)}", enabled=not args.json) as progress:

        def done(index: int, out: dict[str, Any] | None, error: str | None) -> None:
            nonlocal failed
            failed += not (out is not None and out["success"])
            if args.json:
                print_json(
                    out
                    if out is not None
                    else {"task": task.name, "delta_target": list(targets[index]), "success": False, "error": error}
                )
                sys.stdout.flush()
            else:
                progress.write(_many_line(index, len(targets), labels[index], out, error))
                progress.advance()

        if args.via_ros:
            from ros_difftransfer.nodes.client import transfer_many_via_ros

            summary = transfer_many_via_ros(
                task.name,
                [list(t) for t in targets],
                args.method,
                args.seed,
                args.budget or 0,
                args.parallel_candidates or 0,
                timeout=args.timeout,
                on_done=done,
                source_bag=str(args.source.resolve()) if args.source else "",
                shape_names=task.shape_names,
            )
        else:
            from ros_difftransfer.transfer.many import run_transfer_many

            def local_done(o: Any) -> None:
                done(o.index, o.result.to_json() if o.result is not None else None, o.error)

            many = run_transfer_many(
                task,
                targets,
                method=args.method,
                seed=args.seed,
                config=PathSearchConfig(**overrides),
                source_bag=args.source,
                schedule=args.schedule,
                on_done=local_done,
                out_dir=args.out,
                library=library,
            )
            summary = {
                "targets": len(many.outcomes),
                "successes": many.successes,
                "wall_s": many.wall_s,
                "calls": many.calls,
                "targets_per_minute": many.targets_per_minute,
            }
    if not args.json:
        print(
            f"{task.name}: {summary['successes']}/{summary['targets']} targets reached in {summary['wall_s']:.1f} s "
            f"({summary['targets_per_minute']:.2f} targets/min, {summary['calls']} batched simulator calls)"
            + (f"; {len(problems)} bad rows skipped" if problems else ""),
            file=sys.stderr,
            flush=True,
        )
    return 1 if failed or problems else 0


def _many_line(index: int, total: int, label: str, out: dict[str, Any] | None, error: str | None) -> str:
    """One finished target of transfer-many, as a progress line."""
    if out is None:
        return f"target {index + 1}/{total} ({label})  error: {error}"
    unit = "°" if out["distance_unit"] == "deg" else " m"
    return (
        f"target {index + 1}/{total} ({label})  {'reached' if out['success'] else 'failed '}  "
        f"N {out['iterations']}  d {out['distance']:.3g}{unit}  {out['wall_s']:.1f} s  ({out['reason']})"
    )


def _method_options(s: argparse.ArgumentParser, seed: str | None, budget: str) -> None:
    """What `transfer` and `transfer-many` run: --method, --seed and --budget (`seed` and `budget`
    their help)."""
    from ros_difftransfer.methods import DEFAULT_METHOD, method_names

    s.add_argument("--method", default=DEFAULT_METHOD, choices=method_names())
    s.add_argument("--seed", type=int, default=0, help=seed)
    s.add_argument("--budget", type=int, default=0, help=budget)


def _io_options(s: argparse.ArgumentParser, out: str, json: str, via_ros: str, timeout: float) -> None:
    """Where `transfer` and `transfer-many` start from and what they give: --source, --out, --json,
    the library's options, --via-ros and --timeout (`out`, `json`, `via_ros` their help, `timeout`
    the default seconds)."""
    s.add_argument("--source", type=Path, default=None, help="a recorded demonstration bag to start from")
    s.add_argument("--out", type=Path, default=None, help=out)
    s.add_argument("--json", action="store_true", help=json)
    add_library_options(s)
    s.add_argument("--via-ros", action="store_true", help=via_ros)
    s.add_argument("--timeout", type=float, default=timeout, help="seconds to wait for the nodes (--via-ros)")


def add_transfer(sub: Any) -> None:
    s = sub.add_parser("transfer", help="transfer a task's source actions to a new Δs")
    task_choice(s, "transfer")
    target = s.add_mutually_exclusive_group()
    target.add_argument(
        "--delta",
        nargs=6,
        type=float,
        metavar=("DX", "DY", "DZ", "DROLL", "DPITCH", "DYAW"),
        help="object base pose change: metres and radians (default: the task's hard target)",
    )
    target.add_argument(
        "--pose",
        nargs=7,
        type=float,
        metavar=("X", "Y", "Z", "QX", "QY", "QZ", "QW"),
        help="instead of --delta, the object base's target pose: position [m] and unit quaternion, "
        "in the task's frame (its task file's ros.frame; `world` by default)",
    )
    s.add_argument("--frame", default=None, help="the frame --pose is given in; it must be the task's")
    s.add_argument(
        "--shape",
        nargs="+",
        metavar="NAME=VALUE",
        default=None,
        help="a shape task's target shape: its parameters' changes from the source object [m] "
        "(those not named stay 0); with --delta or --pose for both, without them Δs = 0",
    )
    _method_options(s, None, "iterations over all hops (0: default)")
    _io_options(
        s,
        "directory for the result bag",
        "print one JSON object (and no progress)",
        "send the request to running nodes (difftransfer up)",
        1800.0,
    )
    s.set_defaults(fn=cmd_transfer)


def add_transfer_many(sub: Any) -> None:
    s = sub.add_parser("transfer-many", help="transfer to many targets at once, their hops batched")
    task_choice(s, "transfer")
    whence = s.add_mutually_exclusive_group(required=True)
    whence.add_argument(
        "--targets",
        type=Path,
        default=None,
        help="a file of targets: 6 numbers a line (dx dy dz [m] droll dpitch dyaw [rad]; a shape task's "
        "parameters after them), commas or spaces, # comments; or a first row naming the columns "
        "(e.g. 'dx dy standoff'; the others 0); bad rows are reported by line and skipped",
    )
    whence.add_argument(
        "--random",
        type=int,
        default=None,
        metavar="N",
        help="N targets uniform over the task's bounds in its vary dimensions, drawn from --seed",
    )
    _method_options(s, "every run's seed (and --random's draw)", "iterations over all hops per target (0: default)")
    s.add_argument(
        "--parallel-candidates",
        type=int,
        default=0,
        help="hops to the k best-ranked candidates as one batch (0: the default, 1)",
    )
    s.add_argument(
        "--schedule",
        choices=("lockstep", "hops"),
        default="lockstep",
        help="lockstep: every hop of every target one iteration a step (default); hops: a round "
        "of one hop per target at a time",
    )
    _io_options(
        s,
        "directory for the result bags (one per target)",
        "one JSON object a line per target (and no progress)",
        "send the targets to running nodes (difftransfer up)",
        7200.0,
    )
    s.set_defaults(fn=cmd_transfer_many)
