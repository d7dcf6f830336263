"""`difftransfer`: the command line of ros_difftransfer.

Every failure caused by the user's input ends with one line on stderr saying what was wrong,
and a non-zero exit status.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any, NoReturn

from ros_difftransfer.tasks import DEG, KITCHEN_TASKS, TASK_NAMES


#: The plot that `plot BAG` makes (`plot bag BAG`); other plots are other words after `plot`.
PLOT_DEFAULT = "bag"


class UserError(Exception):
    """An error in the user's input: reported as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UserError(f"{self.prog}: {message}")


def _json_default(o: Any) -> Any:
    if hasattr(o, "tolist"):
        return o.tolist()
    return str(o)


def _print_json(obj: dict[str, Any]) -> None:
    print(json.dumps(obj, default=_json_default, allow_nan=True))


def _print_result(r: dict[str, Any]) -> None:
    d = r["delta_target"]
    print(f"task {r['task']}  method {r['method']}  seed {r['seed']}")
    print(f"  Δs_target  x {d[0]:+.3f} m  y {d[1]:+.3f} m  z {d[2]:+.3f} m  "
          f"roll {d[3] / DEG:+.1f}°  pitch {d[4] / DEG:+.1f}°  yaw {d[5] / DEG:+.1f}°")
    print(f"  success    {r['success']}   ({r.get('reason', '')})")
    print(f"  d          {r['distance']:.4g} {r['distance_unit']} (C MuJoCo replay)")
    print(f"  N          {r['iterations']} iterations (gradient steps and sampling generations) over {len(r.get('path', []))} attempts, "
          f"{r.get('subtasks', 0)} sub-tasks")
    print(f"  wall       {r['wall_s']:.1f} s")
    print(f"  bag        {r['bag']}")


def _task_of(args: argparse.Namespace) -> str:
    """The task a command names: --task, else the last --task-file's (registered by main)."""
    return args.task or args.loaded_tasks[-1].name


def _planner_budget(timeout: float = 3.0) -> int | None:
    """The running planner's `budget` parameter (its iterations per run), None when it does not answer."""
    from rcl_interfaces.srv import GetParameters

    from ros_difftransfer.nodes.client import call_service, ros_node
    from ros_difftransfer.nodes.spec import PLANNER

    with ros_node("difftransfer_cli") as (node, executor):
        response = call_service(node, executor, GetParameters, f"/{PLANNER.name}/get_parameters",
                                GetParameters.Request(names=["budget"]), timeout, timeout)
    if response is None or not response.values:
        return None
    return int(response.values[0].integer_value) or None


def cmd_transfer(args: argparse.Namespace) -> int:
    out = _transfer(args)
    _print_json(out) if args.json else _print_result(out)
    return 0 if out["success"] else 1


def _transfer(args: argparse.Namespace) -> dict[str, Any]:
    """Run `transfer` (in this process or through the nodes), its progress on stderr; its JSON."""
    from ros_difftransfer.path_search import PathSearchConfig
    from ros_difftransfer.progress import HopProgress
    from ros_difftransfer.tasks import get_task, validate_delta

    task = get_task(_task_of(args))
    delta = validate_delta(task, task.hard_target if args.delta is None else args.delta)
    overrides: dict[str, Any] = {}
    if args.budget:
        overrides["budget"] = args.budget
    if args.via_ros:
        from ros_difftransfer.nodes.client import transfer_via_ros

        budget = args.budget or (None if args.json else _planner_budget())
        with HopProgress(task, delta, budget, enabled=not args.json) as progress:
            out = transfer_via_ros(task.name, delta.tolist(), args.method, args.seed, args.budget or 0,
                                   str(args.source or ""), timeout=args.timeout, use_action=True,
                                   on_hop=progress.on_feedback)
    else:
        from ros_difftransfer.run import run_transfer

        config = PathSearchConfig(**overrides)
        with HopProgress(task, delta, config.budget, enabled=not args.json) as progress:
            result = run_transfer(task.name, delta, method=args.method, seed=args.seed, config=config,
                                  source_bag=args.source, out_dir=args.out, on_hop=progress.on_hop)
        out = result.to_json()
    return out


def _many_targets(args: argparse.Namespace, task: Any) -> tuple[list[Any], list[str], list[str]]:
    """transfer-many's targets (--targets FILE or --random N), a label per target, and the bad rows."""
    from ros_difftransfer.many import read_targets
    from ros_difftransfer.tasks import random_targets

    if args.targets is not None:
        rows = read_targets(args.targets, task)
        return rows.targets, [f"line {n}" for n in rows.lines], rows.problems
    targets = list(random_targets(task, args.random, args.seed))
    return targets, [f"random {i}" for i in range(len(targets))], []


def cmd_transfer_many(args: argparse.Namespace) -> int:
    """Many targets at once: one JSON line per target (``transfer --json``'s object) with --json,
    else a line per finished target under a bar; bad rows of --targets reported by line, skipped."""
    from ros_difftransfer.path_search import PathSearchConfig
    from ros_difftransfer.progress import RunsProgress
    from ros_difftransfer.tasks import get_task

    task = get_task(_task_of(args))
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
    failed = 0

    with RunsProgress(len(targets), f"{task.name} x {len(targets)}", enabled=not args.json) as progress:
        def done(index: int, out: dict[str, Any] | None, error: str | None) -> None:
            nonlocal failed
            failed += not (out is not None and out["success"])
            if args.json:
                _print_json(out if out is not None else {"task": task.name, "delta_target": list(targets[index]),
                                                         "success": False, "error": error})
                sys.stdout.flush()
            else:
                progress.write(_many_line(index, len(targets), labels[index], out, error))
                progress.advance()

        if args.via_ros:
            from ros_difftransfer.nodes.client import transfer_many_via_ros

            summary = transfer_many_via_ros(task.name, [list(t) for t in targets], args.method, args.seed,
                                            args.budget or 0, args.parallel_candidates or 0, timeout=args.timeout,
                                            on_done=done)
        else:
            from ros_difftransfer.many import run_transfer_many

            def local_done(o: Any) -> None:
                done(o.index, o.result.to_json() if o.result is not None else None, o.error)

            many = run_transfer_many(task.name, targets, method=args.method, seed=args.seed,
                                     config=PathSearchConfig(**overrides), source_bag=args.source,
                                     schedule=args.schedule, on_done=local_done, out_dir=args.out)
            summary = {"targets": len(many.outcomes), "successes": many.successes, "wall_s": many.wall_s,
                       "calls": many.calls, "targets_per_minute": many.targets_per_minute}
    if not args.json:
        print(f"{task.name}: {summary['successes']}/{summary['targets']} targets reached in {summary['wall_s']:.1f} s "
              f"({summary['targets_per_minute']:.2f} targets/min, {summary['calls']} batched simulator calls)"
              + (f"; {len(problems)} bad rows skipped" if problems else ""), file=sys.stderr, flush=True)
    return 1 if failed or problems else 0


def _many_line(index: int, total: int, label: str, out: dict[str, Any] | None, error: str | None) -> str:
    """One finished target of transfer-many, as a progress line."""
    if out is None:
        return f"target {index + 1}/{total} ({label})  error: {error}"
    unit = "°" if out["distance_unit"] == "deg" else " m"
    return (f"target {index + 1}/{total} ({label})  {'reached' if out['success'] else 'failed '}  "
            f"N {out['iterations']}  d {out['distance']:.3g}{unit}  {out['wall_s']:.1f} s  ({out['reason']})")


def cmd_verify(args: argparse.Namespace) -> int:
    from ros_difftransfer.bags import read_actions
    from ros_difftransfer.scene import scene_facts
    from ros_difftransfer.tasks import get_task
    from ros_difftransfer.verify import replay

    rec = read_actions(args.bag)
    task = get_task(rec.task)
    rep = replay(task, rec.actuator_targets, rec.delta, rec.initial_qpos, rec.initial_qvel,
                 solver_iterations=args.solver_iterations)
    out = {"bag": str(args.bag), "task": rec.task, "delta": rec.delta.tolist(), "distance": rep.distance,
           "distance_unit": task.unit, "success": rep.success, "scene_matches": rec.scene_sha256 == scene_facts(task.name).sha256}
    if args.json:
        _print_json(out)
    else:
        print(f"{rec.task}: d = {rep.distance:.4g} {task.unit}, success {rep.success}"
              + ("" if out["scene_matches"] else "  (warning: the scene file changed since this bag was written)"))
    return 0 if rep.success else 1


def cmd_demos(args: argparse.Namespace) -> int:
    from ros_difftransfer.demos import generate_demos

    names = (args.task or []) + [t.name for t in args.loaded_tasks]
    for name, dist, ok, path in generate_demos(names or list(TASK_NAMES), force=args.force):
        print(f"{name}: d = {dist:.4g} at Δs = 0, success {ok} -> {path}")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """The main job: bring the three nodes up, request a transfer by the Transfer action (its
    feedback shown per hop), print it, stop; then a video and a plot of its result bag."""
    from ros_difftransfer.tasks import get_task

    task = get_task("close_grill")
    print(f"Diff-Transfer on {task.name} to its default target: {task.description}", flush=True)
    ns = argparse.Namespace(task=task.name, delta=list(task.hard_target), method="diff-transfer", seed=0, budget=0,
                            source=None, out=args.out, json=False, via_ros=not args.in_process, timeout=1800.0)
    if args.in_process:
        out = _transfer(ns)
    else:
        from ros_difftransfer.nodes.supervisor import start

        with start(ready_timeout=None) as nodes:
            print(f"nodes ready in {nodes.wait_ready(900.0):.1f} s; requesting the transfer by the Transfer action",
                  flush=True)
            out = _transfer(ns)
    _print_result(out)
    if out.get("bag"):
        _pictures(Path(out["bag"]))
    return 0 if out["success"] else 1


def _pictures(bag: Path) -> None:
    """A video (MP4: a GIF of a whole replay is 20 times larger) and a plot of a result bag next to
    it, their paths printed; a one-line note instead of the video where this machine cannot render."""
    from ros_difftransfer.plot import plot_bag
    from ros_difftransfer.render import RenderError, render_bag

    try:
        print(f"  video      {render_bag(bag, bag.with_name(bag.name + '.mp4'))}", flush=True)
    except RenderError as exc:
        print(f"  video      not made: {exc}", flush=True)
    print(f"  plot       {plot_bag(bag)}", flush=True)


def cmd_up(args: argparse.Namespace) -> int:
    from ros_difftransfer.nodes.supervisor import Respawn, up

    files = [str(p.resolve()) for p in args.task_files]
    ros_args = ["-p", "task_files:=[" + ", ".join(repr(f) for f in files) + "]"] if files else []
    if args.sims < 1:
        raise UserError(f"difftransfer up: --sims must be >= 1, got {args.sims}")
    return up(args.nodes or None, args.params_file, ros_args=ros_args, respawn=None if args.no_respawn else Respawn(),
              log_dir=args.log_dir, sims=args.sims)


def cmd_graph(args: argparse.Namespace) -> int:
    from ros_difftransfer.nodes.graph import graph

    print(graph(timeout=args.timeout))
    return 0


def cmd_run(args: argparse.Namespace) -> NoReturn:
    from ros_difftransfer.nodes import entry
    from ros_difftransfer.nodes.supervisor import run_node

    entry.end_process(run_node(args.node, args.ros_args))


def cmd_bag_info(args: argparse.Namespace) -> int:
    from ros_difftransfer.bags import bag_info, format_bag_info

    info = bag_info(args.bag)
    _print_json(info) if args.json else print(format_bag_info(info))
    return 0


def cmd_bag_reindex(args: argparse.Namespace) -> int:
    from ros_difftransfer.bags import reindex

    result = reindex(args.bag)
    if args.json:
        _print_json({"bag": str(result.path), "changed": result.changed, "message_count": result.message_count,
                     "counts": result.counts, "dropped_bytes": result.dropped_bytes,
                     "backup": str(result.backup) if result.backup else None})
    else:
        print(result.describe())
    return 0


def cmd_bag_play(args: argparse.Namespace) -> int:
    from ros_difftransfer.nodes.player_node import format_result, play

    out = play(args.bag, rate=args.rate, loop=args.loop, topics=args.topics, execute=args.execute, timeout=args.timeout)
    _print_json(out) if args.json else print(format_result(out))
    return 0 if out.get("success", True) else 1


def cmd_render(args: argparse.Namespace) -> int:
    from ros_difftransfer.render import default_render_path, render_bag

    out = render_bag(args.bag, args.out or default_render_path(args.bag), width=args.width, height=args.height,
                     fps=args.fps, frame=args.frame)
    print(out)
    return 0


def cmd_plot_bag(args: argparse.Namespace) -> int:
    from ros_difftransfer.plot import plot_bag

    print(plot_bag(args.bag, args.out))
    return 0


def cmd_plot_landscape(args: argparse.Namespace) -> int:
    from ros_difftransfer.landscape import plot_landscape

    print(plot_landscape(args.bag, args.out, resolution=args.resolution))
    return 0


def cmd_maml_train(args: argparse.Namespace) -> int:
    """Meta-train the MAML baseline's policy of one task and save its checkpoint."""
    import time

    from ros_difftransfer.demos import load_source
    from ros_difftransfer.methods.maml import MAMLConfig, checkpoint_path, meta_train, write_readme
    from ros_difftransfer.solver import LocalSolver
    from ros_difftransfer.tasks import get_task

    task = get_task(_task_of(args))
    if args.epochs < 1 or args.max_minutes < 0 or args.every < 1:
        raise UserError(f"difftransfer maml-train: --epochs and --every must be >= 1 and --max-minutes >= 0, got "
                        f"{args.epochs}, {args.every} and {args.max_minutes}")
    config = MAMLConfig(epochs=args.epochs)
    out = args.out or checkpoint_path(task.name)
    clock: dict[str, float] = {}

    def on_epoch(epoch: int, meta: float, inner: float) -> None:
        now = time.perf_counter()
        clock.setdefault("first", now)
        per_epoch = (now - clock["first"]) / (epoch - 1) if epoch > 1 else now - clock["start"]
        if epoch == 1 or epoch % args.every == 0 or epoch == config.epochs:
            print(f"{task.name} epoch {epoch}/{config.epochs}  meta-loss {meta:.4g}  before adaptation {inner:.4g}  "
                  f"{per_epoch:.2f} s/epoch{' (with compiling)' if epoch == 1 else ''}", flush=True)

    def out_of_time() -> bool:
        return args.max_minutes > 0 and "first" in clock and time.perf_counter() - clock["first"] > 60 * args.max_minutes

    print(f"{task.name}: meta-training for {config.epochs} epochs"
          + (f" or {args.max_minutes:g} minutes after the first (compiling) epoch" if args.max_minutes else "")
          + f", checkpoint {out}", flush=True)
    clock["start"] = time.perf_counter()
    ckpt = meta_train(task, load_source(task), LocalSolver(task.name, knots=config.knots), config, save_to=out,
                      on_epoch=on_epoch, should_stop=out_of_time,
                      stop_reason=f"time limit: {args.max_minutes:g} minutes after the first epoch")
    print(f"{task.name}: {ckpt.epochs} epochs in {ckpt.wall_s:.0f} s{f' ({ckpt.stopped})' if ckpt.stopped else ''}, "
          f"meta-loss {ckpt.meta_loss[0] if ckpt.meta_loss else float('nan'):.4g} -> "
          f"{ckpt.meta_loss[-1] if ckpt.meta_loss else float('nan'):.4g}; {out}", flush=True)
    print(f"wrote {write_readme(Path(out).parent)}")
    return 0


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


def cmd_bench(args: argparse.Namespace) -> int:
    from ros_difftransfer import benchmark

    names = (args.tasks or []) + [t.name for t in args.loaded_tasks]
    if args.what == "paper":
        from ros_difftransfer import protocol
        from ros_difftransfer.methods import method_names

        if args.landscapes:
            for png in protocol.landscapes(names or list(TASK_NAMES), Path(args.out) if args.out else protocol.RESULTS):
                print(f"wrote {png}")
            return 0

        page = protocol.bench_paper(names or list(TASK_NAMES), args.methods or list(method_names()),
                                    jobs=args.jobs or max(1, (os.cpu_count() or 2) // 2),
                                    out=Path(args.out) if args.out else protocol.RUNS_FILE,
                                    n_targets=protocol.N_TARGETS if args.targets is None else args.targets,
                                    seeds=args.seeds, limit=args.limit, render_only=args.render_only)
        print(f"wrote {page}")
        return 0
    if args.what == "physics":
        from ros_difftransfer import physics_bench

        return physics_bench.main(names or list(KITCHEN_TASKS), args.out)
    if args.what == "scale":
        from ros_difftransfer.scale_bench import PARTS, bench_scale

        if args.methods and len(args.methods) > 1:
            raise ValueError(f"bench scale measures one method at a time, got {len(args.methods)}: {' '.join(args.methods)}")
        counts = list(args.many) + ([256] if args.with_256 and 256 not in args.many else [])
        batches = [b for b in (1, 4, 16, 64, 256, 1024, 4096) if b <= args.max_batch] if args.max_batch else None
        bench_scale((names or ["close_grill"])[0], counts, batches=batches, sequential_sample=args.sequential_sample,
                    budget=args.budget or None, out_dir=Path(args.out) if args.out else None,
                    parts=args.parts or PARTS, schedules=args.schedules or ("lockstep", "hops"),
                    method=args.methods[0] if args.methods else None)
        return 0
    if args.what == "via-ros":
        return benchmark.main(args.what, names or list(KITCHEN_TASKS), out=args.out, targets=args.targets)
    return benchmark.main(args.what, names or list(TASK_NAMES), args.seeds, jobs=args.jobs, out=args.out,
                          methods=tuple(args.methods or ()))


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="difftransfer", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("demo", help="the main job: Diff-Transfer on Close Grill to its default target, via the nodes")
    s.add_argument("--out", type=Path, default=None, help="directory for the result bag (with --in-process)")
    s.add_argument("--in-process", action="store_true", help="run the library in this process, without ROS")
    s.set_defaults(fn=cmd_demo)

    from ros_difftransfer.nodes.spec import LAUNCHED
    from ros_difftransfer.methods import DEFAULT_METHOD, method_names

    node_keys = ", ".join(n.key for n in LAUNCHED)

    s = sub.add_parser("transfer", help="transfer a task's source actions to a new Δs")
    which = s.add_mutually_exclusive_group(required=True)
    which.add_argument("--task", choices=TASK_NAMES)
    which.add_argument("--task-file", dest="task_files", action="append", type=Path, default=[],
                       help="a task YAML file (README: Your own task): transfer that task")
    s.add_argument("--delta", nargs=6, type=float, metavar=("DX", "DY", "DZ", "DROLL", "DPITCH", "DYAW"),
                   help="object base pose change: metres and radians (default: the task's hard target)")
    s.add_argument("--method", default=DEFAULT_METHOD, choices=method_names())
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--budget", type=int, default=0, help="iterations over all hops (0: default)")
    s.add_argument("--source", type=Path, default=None, help="a recorded demonstration bag to start from")
    s.add_argument("--out", type=Path, default=None, help="directory for the result bag")
    s.add_argument("--json", action="store_true", help="print one JSON object (and no progress)")
    s.add_argument("--via-ros", action="store_true", help="send the request to running nodes (difftransfer up)")
    s.add_argument("--timeout", type=float, default=1800.0, help="seconds to wait for the nodes (--via-ros)")
    s.set_defaults(fn=cmd_transfer)

    s = sub.add_parser("transfer-many", help="transfer to many targets at once, their hops batched")
    which = s.add_mutually_exclusive_group(required=True)
    which.add_argument("--task", choices=TASK_NAMES)
    which.add_argument("--task-file", dest="task_files", action="append", type=Path, default=[],
                       help="a task YAML file (README: Your own task): transfer that task")
    whence = s.add_mutually_exclusive_group(required=True)
    whence.add_argument("--targets", type=Path, default=None,
                        help="a file of targets: 6 numbers a line (dx dy dz [m] droll dpitch dyaw [rad]), "
                             "commas or spaces, # comments; bad rows are reported by line and skipped")
    whence.add_argument("--random", type=int, default=None, metavar="N",
                        help="N targets uniform over the task's bounds in its vary dimensions, drawn from --seed")
    s.add_argument("--method", default=DEFAULT_METHOD, choices=method_names())
    s.add_argument("--seed", type=int, default=0, help="every run's seed (and --random's draw)")
    s.add_argument("--budget", type=int, default=0, help="iterations over all hops per target (0: default)")
    s.add_argument("--parallel-candidates", type=int, default=0,
                   help="hops to the k best-ranked candidates as one batch (0: the default, 1)")
    s.add_argument("--schedule", choices=("lockstep", "hops"), default="lockstep",
                   help="lockstep: every hop of every target one iteration a step (default); hops: a round "
                        "of one hop per target at a time")
    s.add_argument("--source", type=Path, default=None, help="a recorded demonstration bag to start from")
    s.add_argument("--out", type=Path, default=None, help="directory for the result bags (one per target)")
    s.add_argument("--json", action="store_true", help="one JSON object a line per target (and no progress)")
    s.add_argument("--via-ros", action="store_true", help="send the targets to running nodes (difftransfer up)")
    s.add_argument("--timeout", type=float, default=7200.0, help="seconds to wait for the nodes (--via-ros)")
    s.set_defaults(fn=cmd_transfer_many)

    s = sub.add_parser("verify", help="replay a result bag in C MuJoCo and report d")
    s.add_argument("bag", type=Path)
    s.add_argument("--json", action="store_true")
    s.add_argument("--solver-iterations", type=int, default=None, help="override the MJCF's solver iterations")
    _task_files_option(s)
    s.set_defaults(fn=cmd_verify)

    s = sub.add_parser("tasks", help="list the tasks: description, bounds, whether a benchmark judges them")
    s.add_argument("--json", action="store_true", help="one JSON object a line per task")
    s.add_argument("--reach-bounds", metavar="TASK", choices=KITCHEN_TASKS, default=None,
                   help="instead, the reachability check that chose a kitchen task's bounds (minutes)")
    _task_files_option(s, "also list the task in this YAML file")
    s.set_defaults(fn=cmd_tasks)

    s = sub.add_parser("demos", help="regenerate the source demonstrations under bags/")
    s.add_argument("--task", action="append", choices=TASK_NAMES)
    s.add_argument("--force", action="store_true", help="replace existing demonstration bags")
    _task_files_option(s, "also make the demonstration of the task in this YAML file")
    s.set_defaults(fn=cmd_demos)

    s = sub.add_parser("up", help=f"start the {node_keys} nodes; Ctrl-C stops them")
    s.add_argument("--nodes", nargs="*", choices=[n.key for n in LAUNCHED])
    s.add_argument("--params-file", type=Path, default=None, help="ROS parameter YAML (default: config/params.yaml)")
    s.add_argument("--sims", type=int, default=1, help="sim nodes to start (difftransfer_sim, difftransfer_sim_1, ...); "
                                                       "the transfer node spreads its batched calls over them")
    _task_files_option(s, "a task YAML file for the nodes to load (their task_files parameter)")
    s.add_argument("--no-respawn", action="store_true",
                   help="stop every node when one dies (default: start the dead one again, with a back-off)")
    s.add_argument("--log-dir", type=Path, default=None, help="write each node's output to LOG_DIR/<node>.log")
    s.set_defaults(fn=cmd_up)

    s = sub.add_parser("graph", help="list the ROS graph: nodes, topics, services, actions")
    s.add_argument("--timeout", type=float, default=5.0)
    s.set_defaults(fn=cmd_graph)

    s = sub.add_parser("run", help=f"run one node in this process ({node_keys})")
    s.add_argument("node", help=node_keys)
    s.add_argument("ros_args", nargs=argparse.REMAINDER, help="--ros-args ...")
    s.set_defaults(fn=cmd_run)

    s = sub.add_parser("bag", help="rosbag2 MCAP bags: info, play, reindex")
    bag = s.add_subparsers(dest="bag_command", required=True, parser_class=_Parser)
    b = bag.add_parser("info", help="topics, types, counts and duration, like `ros2 bag info`")
    b.add_argument("bag", type=Path)
    b.add_argument("--json", action="store_true")
    b.set_defaults(fn=cmd_bag_info)
    b = bag.add_parser("reindex", help="rebuild a bag whose writer died (its .mcap and metadata.yaml), "
                                       "like `ros2 bag reindex`")
    b.add_argument("bag", type=Path)
    b.add_argument("--json", action="store_true")
    b.set_defaults(fn=cmd_bag_reindex)
    b = bag.add_parser("play", help="republish a bag with its recorded timing, or --execute its actions")
    b.add_argument("bag", type=Path)
    b.add_argument("--rate", type=float, default=1.0)
    b.add_argument("--loop", action="store_true")
    b.add_argument("--topics", nargs="*", default=None)
    b.add_argument("--execute", action="store_true", help="send the recorded actions to the sim node, report d")
    b.add_argument("--timeout", type=float, default=120.0)
    b.add_argument("--json", action="store_true")
    b.set_defaults(fn=cmd_bag_play)

    s = sub.add_parser("bench", help="benchmarks that print figures")
    s.add_argument("what", choices=("core", "nodes", "paper", "physics", "scale", "via-ros"),
                   help="core: simulator figures; nodes: cost through the nodes; paper: the held-out protocol; "
                        "via-ros: default and random targets through the nodes (default: the kitchen tasks); "
                        "physics: MJX against C, gradients against finite differences, ms per rollout "
                        "(default: the kitchen tasks); scale: batching (gradient batches, whole transfers, "
                        "targets per minute)")
    s.add_argument("--tasks", nargs="*", choices=TASK_NAMES)
    s.add_argument("--seeds", type=int, default=5, help="seeds of the stochastic methods (paper)")
    s.add_argument("--methods", nargs="*", choices=method_names(), default=None, help="(paper; default: all) the method of the transfers (scale: one; default: the default)")
    s.add_argument("--jobs", type=int, default=None, help="parallel processes (paper; default: cores / 2)")
    s.add_argument("--targets", type=int, default=None,
                   help="random targets per task, plus the hard one (paper; default 20); random targets (via-ros; default 2)")
    s.add_argument("--limit", type=int, default=None, help="run at most this many jobs, then render (paper)")
    s.add_argument("--render-only", action="store_true", help="only render results/README.md (paper)")
    s.add_argument("--landscapes", action="store_true",
                   help="instead, the Q landscape per task: a diff-transfer-paper run to its hard target, "
                        "results/landscape_<task>.png (paper)")
    s.add_argument("--out", default=None, help="the runs file (paper; default: results/paper_runs.jsonl); the "
                                               "directory of scale_<backend>.json/.md (scale; default: results/)")
    s.add_argument("--many", type=int, nargs="*", default=[1, 16], help="target counts (scale; default: 1 16)")
    s.add_argument("--with-256", action="store_true", help="also 256 targets (scale; long on a CPU)")
    s.add_argument("--schedules", nargs="+", choices=("lockstep", "hops"), default=None,
                   help="batched schedules of the targets part (scale; default: both)")
    s.add_argument("--parts", nargs="+", choices=("gradients", "transfer", "targets"), default=None,
                   help="what to measure (scale; default: all; a subset keeps the file's other parts)")
    s.add_argument("--max-batch", type=int, default=0,
                   help="largest gradient batch B (scale; default: 256 on a CPU, 4096 on a GPU)")
    s.add_argument("--sequential-sample", type=int, default=0,
                   help="sequential runs measured per target count (scale; default: 16 on a CPU, 4 on a GPU)")
    s.add_argument("--budget", type=int, default=0, help="iterations per target (scale; default: the method's)")
    _task_files_option(s, "also bench the task in this YAML file")
    s.set_defaults(fn=cmd_bench)

    s = sub.add_parser("maml-train", help="meta-train the MAML baseline's policy of a task (results/maml/<task>.pt)")
    which = s.add_mutually_exclusive_group(required=True)
    which.add_argument("--task", choices=TASK_NAMES)
    which.add_argument("--task-file", dest="task_files", action="append", type=Path, default=[],
                       help="a task YAML file (README: Your own task): meta-train that task")
    s.add_argument("--epochs", type=int, default=1000, help="meta-training epochs (the paper's 1000)")
    s.add_argument("--max-minutes", type=float, default=0.0,
                   help="stop after this many minutes of training, not counting the first (compiling) epoch, "
                        "and save the epochs run (0: no limit)")
    s.add_argument("--every", type=int, default=10, help="print a line every this many epochs")
    s.add_argument("--out", type=Path, default=None,
                   help="checkpoint file (default: results/maml/<task>.pt, or $DIFFTRANSFER_MAML_DIR/<task>.pt)")
    s.set_defaults(fn=cmd_maml_train)

    s = sub.add_parser("render", help="video (.mp4, .gif) or frame (.png) of a result bag's source and final replays")
    s.add_argument("bag", type=Path)
    s.add_argument("--out", type=Path, default=None, help="FILE.mp4, FILE.gif or FILE.png (default: <bag>.gif)")
    s.add_argument("--width", type=int, default=320, help="pixels per panel (even)")
    s.add_argument("--height", type=int, default=240, help="pixels (even)")
    s.add_argument("--fps", type=float, default=25.0, help="video frames per second of replay time")
    s.add_argument("--frame", type=int, default=None, help="the control step a .png shows (default: the last)")
    _task_files_option(s)
    s.set_defaults(fn=cmd_render)

    s = sub.add_parser("plot", help="plots of a result bag (PNG): `plot BAG`, or `plot KIND ...`")
    kinds = s.add_subparsers(dest="plot_kind", required=True, parser_class=_Parser, metavar="KIND")
    b = kinds.add_parser(PLOT_DEFAULT, help="object joint over time, the path of sub-tasks, per-hop loss and "
                                            "iterations (what `plot BAG` does)")
    b.add_argument("bag", type=Path)
    b.add_argument("--out", type=Path, default=None, help="FILE.png (default: <bag>_plot.png)")
    _task_files_option(b)
    b.set_defaults(fn=cmd_plot_bag)
    b = kinds.add_parser("landscape", help="the run's fine-tuned Q over translation x orientation between source "
                                           "and target, with its path (runs of diff-transfer, diff-transfer-paper, "
                                           "lambda0)")
    b.add_argument("bag", type=Path)
    b.add_argument("--out", type=Path, default=None, help="FILE.png (default: <bag>_landscape.png)")
    b.add_argument("--resolution", type=int, default=61, help="grid points per axis")
    _task_files_option(b)
    b.set_defaults(fn=cmd_plot_landscape)
    p.plot_kinds = kinds  # type: ignore[attr-defined]  # parse_args puts PLOT_DEFAULT before a bag
    return p


def _task_files_option(s: argparse.ArgumentParser, text: str = "a task YAML file whose task the bag is of") -> None:
    s.add_argument("--task-file", dest="task_files", action="append", type=Path, default=[], help=text)


def parse_args(argv: list[str] | None, parser: argparse.ArgumentParser | None = None) -> argparse.Namespace:
    """Parse the command line; `plot BAG` means `plot bag BAG`, so that `plot KIND ...` can name other
    plots (a subparser of `plot`) beside it."""
    parser = parser or build_parser()
    words = list(sys.argv[1:] if argv is None else argv)
    if words and words[0] == "plot" and (len(words) == 1 or words[1] not in parser.plot_kinds.choices  # type: ignore[attr-defined]
                                         and words[1] not in ("-h", "--help")):
        words.insert(1, PLOT_DEFAULT)
    return parser.parse_args(words)


def main(argv: list[str] | None = None) -> int:
    try:
        args = parse_args(argv)
        from ros_difftransfer.tasks import register_task_files

        args.loaded_tasks = register_task_files(getattr(args, "task_files", None) or [])
        return int(args.fn(args))
    except UserError as e:
        print(str(e), file=sys.stderr)
        return 2
    except (ValueError, FileNotFoundError, FileExistsError) as e:
        print(f"difftransfer: error: {e}", file=sys.stderr)
        return 2
    except RuntimeError as e:  # BagError, a missing ROS peer (PeerError), a transfer the nodes refused
        print(f"difftransfer: error: {e}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("difftransfer: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
