"""`difftransfer up`, `graph` and `run`: the ROS 2 nodes."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, NoReturn

from ros_difftransfer.cli.common import UserError, node_keys, task_files_option


def cmd_up(args: argparse.Namespace) -> int:
    from ros_difftransfer.nodes.supervisor import Respawn, up

    files = [str(p.resolve()) for p in args.task_files]
    ros_args = ["-p", "task_files:=[" + ", ".join(repr(f) for f in files) + "]"] if files else []
    if args.sims < 1:
        raise UserError(f"difftransfer up: --sims must be >= 1, got {args.sims}")
    return up(
        args.nodes or None,
        args.params_file,
        ros_args=ros_args,
        respawn=None if args.no_respawn else Respawn(),
        log_dir=args.log_dir,
        sims=args.sims,
    )


def cmd_graph(args: argparse.Namespace) -> int:
    from ros_difftransfer.nodes.graph import graph

    print(graph(timeout=args.timeout))
    return 0


def cmd_run(args: argparse.Namespace) -> NoReturn:
    from ros_difftransfer.nodes import entry
    from ros_difftransfer.nodes.supervisor import run_node

    entry.end_process(run_node(args.node, args.ros_args))


def add_up(sub: Any) -> None:
    from ros_difftransfer.nodes.spec import LAUNCHED

    s = sub.add_parser("up", help=f"start the {node_keys()} nodes; Ctrl-C stops them")
    s.add_argument("--nodes", nargs="*", choices=[n.key for n in LAUNCHED])
    s.add_argument("--params-file", type=Path, default=None, help="ROS parameter YAML (default: config/params.yaml)")
    s.add_argument(
        "--sims",
        type=int,
        default=1,
        help="sim nodes to start (difftransfer_sim, difftransfer_sim_1, ...); "
        "the transfer node spreads its batched calls over them",
    )
    task_files_option(s, "a task YAML file for the nodes to load (their task_files parameter)")
    s.add_argument(
        "--no-respawn",
        action="store_true",
        help="stop every node when one dies (default: start the dead one again, with a back-off)",
    )
    s.add_argument("--log-dir", type=Path, default=None, help="write each node's output to LOG_DIR/<node>.log")
    s.set_defaults(fn=cmd_up)


def add_graph(sub: Any) -> None:
    s = sub.add_parser("graph", help="list the ROS graph: nodes, topics, services, actions")
    s.add_argument("--timeout", type=float, default=5.0)
    s.set_defaults(fn=cmd_graph)


def add_run(sub: Any) -> None:
    s = sub.add_parser("run", help=f"run one node in this process ({node_keys()})")
    s.add_argument("node", help=node_keys())
    s.add_argument("ros_args", nargs=argparse.REMAINDER, help="--ros-args ...")
    s.set_defaults(fn=cmd_run)
