"""`difftransfer`: the command line of ros_difftransfer.

Every failure caused by the user's input ends with one line on stderr saying what was wrong,
and a non-zero exit status.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, NoReturn

from ros_difftransfer.tasks import DEG, TASK_NAMES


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
    print(f"  N          {r['iterations']} gradient iterations over {len(r.get('path', []))} attempts, "
          f"{r.get('subtasks', 0)} sub-tasks")
    print(f"  wall       {r['wall_s']:.1f} s")
    print(f"  bag        {r['bag']}")


def cmd_transfer(args: argparse.Namespace) -> int:
    from ros_difftransfer.path_search import PathSearchConfig

    overrides: dict[str, Any] = {}
    if args.budget:
        overrides["budget"] = args.budget
    if args.via_ros:
        from ros_difftransfer.nodes.client import transfer_via_ros

        out = transfer_via_ros(args.task, args.delta, args.method, args.seed, args.budget or 0,
                               str(args.source or ""), timeout=args.timeout)
    else:
        from ros_difftransfer.run import run_transfer

        result = run_transfer(args.task, args.delta, method=args.method, seed=args.seed,
                              config=PathSearchConfig(**overrides), source_bag=args.source, out_dir=args.out)
        out = result.to_json()
    _print_json(out) if args.json else _print_result(out)
    return 0 if out["success"] else 1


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

    for name, dist, ok, path in generate_demos(args.task or list(TASK_NAMES), force=args.force):
        print(f"{name}: d = {dist:.4g} at Δs = 0, success {ok} -> {path}")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """The main job: bring the three nodes up, request a transfer by service, print it, stop."""
    from ros_difftransfer.tasks import get_task

    task = get_task("close_grill")
    print(f"Diff-Transfer on {task.name} to its default target: {task.description}", flush=True)
    if args.in_process:
        ns = argparse.Namespace(task=task.name, delta=list(task.hard_target), method="diff-transfer", seed=0,
                                budget=0, source=None, out=args.out, json=False, via_ros=False, timeout=0)
        return cmd_transfer(ns)
    from ros_difftransfer.nodes.client import transfer_via_ros
    from ros_difftransfer.nodes.supervisor import start

    with start(ready_timeout=None) as nodes:
        print(f"nodes ready in {nodes.wait_ready(900.0):.1f} s; requesting the transfer by service", flush=True)
        out = transfer_via_ros(task.name, list(task.hard_target), "diff-transfer", 0, 0, "", timeout=1800.0)
    _print_result(out)
    return 0 if out["success"] else 1


def cmd_up(args: argparse.Namespace) -> int:
    from ros_difftransfer.nodes.supervisor import Respawn, up

    return up(args.nodes or None, args.params_file, respawn=None if args.no_respawn else Respawn(),
              log_dir=args.log_dir)


def cmd_graph(args: argparse.Namespace) -> int:
    from ros_difftransfer.nodes.graph import graph

    print(graph(timeout=args.timeout))
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from ros_difftransfer.nodes.supervisor import run_node

    return run_node(args.node, args.ros_args)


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


def cmd_bench(args: argparse.Namespace) -> int:
    from ros_difftransfer import benchmark

    return benchmark.main(args.what, args.tasks or list(TASK_NAMES), args.seeds, jobs=args.jobs, out=args.out,
                          methods=tuple(args.methods))


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="difftransfer", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("demo", help="the main job: Diff-Transfer on Close Grill to its default target, via the nodes")
    s.add_argument("--out", type=Path, default=None, help="directory for the result bag (with --in-process)")
    s.add_argument("--in-process", action="store_true", help="run the library in this process, without ROS")
    s.set_defaults(fn=cmd_demo)

    from ros_difftransfer.nodes.spec import LAUNCHED
    from ros_difftransfer.run import METHODS

    node_keys = ", ".join(n.key for n in LAUNCHED)

    s = sub.add_parser("transfer", help="transfer a task's source actions to a new Δs")
    s.add_argument("--task", required=True, choices=TASK_NAMES)
    s.add_argument("--delta", required=True, nargs=6, type=float, metavar=("DX", "DY", "DZ", "DROLL", "DPITCH", "DYAW"),
                   help="object base pose change: metres and radians")
    s.add_argument("--method", default="diff-transfer", choices=METHODS)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--budget", type=int, default=0, help="gradient iterations over all hops (0: default)")
    s.add_argument("--source", type=Path, default=None, help="a recorded demonstration bag to start from")
    s.add_argument("--out", type=Path, default=None, help="directory for the result bag")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--via-ros", action="store_true", help="send the request to running nodes (difftransfer up)")
    s.add_argument("--timeout", type=float, default=1800.0, help="seconds to wait for the nodes (--via-ros)")
    s.set_defaults(fn=cmd_transfer)

    s = sub.add_parser("verify", help="replay a result bag in C MuJoCo and report d")
    s.add_argument("bag", type=Path)
    s.add_argument("--json", action="store_true")
    s.add_argument("--solver-iterations", type=int, default=None, help="override the MJCF's solver iterations")
    s.set_defaults(fn=cmd_verify)

    s = sub.add_parser("demos", help="regenerate the source demonstrations under bags/")
    s.add_argument("--task", action="append", choices=TASK_NAMES)
    s.add_argument("--force", action="store_true", help="replace existing demonstration bags")
    s.set_defaults(fn=cmd_demos)

    s = sub.add_parser("up", help=f"start the {node_keys} nodes; Ctrl-C stops them")
    s.add_argument("--nodes", nargs="*", choices=[n.key for n in LAUNCHED])
    s.add_argument("--params-file", type=Path, default=None, help="ROS parameter YAML (default: config/params.yaml)")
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
    s.add_argument("what", choices=("core", "nodes", "methods"))
    s.add_argument("--tasks", nargs="*", choices=TASK_NAMES)
    s.add_argument("--seeds", type=int, default=5)
    s.add_argument("--methods", nargs="*", choices=METHODS, default=list(METHODS))
    s.add_argument("--jobs", type=int, default=None, help="parallel processes (methods; default: cores / 2)")
    s.add_argument("--out", default=None, help="JSON lines of every run (methods)")
    s.set_defaults(fn=cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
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
