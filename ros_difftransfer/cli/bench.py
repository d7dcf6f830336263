"""`difftransfer bench`: benchmarks that print figures."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from ros_difftransfer.cli.common import task_files_option
from ros_difftransfer.tasks import KITCHEN_TASKS, PAPER_TASKS, TASK_NAMES


def cmd_bench(args: argparse.Namespace) -> int:
    names = (args.tasks or []) + [t.name for t in args.loaded_tasks]
    if args.what == "paper":
        from ros_difftransfer.experiments import protocol, traces
        from ros_difftransfer.methods import method_names

        if args.retrace:
            traces.retrace(
                names or list(KITCHEN_TASKS),
                args.methods or ["diff-transfer"],
                out=Path(args.out) if args.out else protocol.RUNS_FILE,
            )
            return 0
        if args.landscapes:
            for png in protocol.landscapes(names or list(TASK_NAMES), Path(args.out) if args.out else protocol.RESULTS):
                print(f"wrote {png}")
            return 0

        part = protocol.Slice(
            names or list(TASK_NAMES),
            args.methods or list(method_names()),
            jobs=args.jobs or max(1, (os.cpu_count() or 2) // 2),
            out=Path(args.out) if args.out else protocol.RUNS_FILE,
            n_targets=protocol.N_TARGETS if args.targets is None else args.targets,
            seeds=args.seeds,
            limit=args.limit,
            first_seed=args.first_seed,
            checkpoints=Path(args.checkpoints) if args.checkpoints else None,
        )
        page = protocol.bench_paper(part, render_only=args.render_only)
        print(f"wrote {page}")
        return 0
    if args.what == "physics":
        from ros_difftransfer.experiments import physics_bench

        return physics_bench.main(names or list(KITCHEN_TASKS), args.out)
    if args.what == "scale":
        from ros_difftransfer.experiments.scale_bench import PARTS, bench_scale

        if args.methods and len(args.methods) > 1:
            raise ValueError(
                f"bench scale measures one method at a time, got {len(args.methods)}: {' '.join(args.methods)}"
            )
        counts = list(args.many) + ([256] if args.with_256 and 256 not in args.many else [])
        batches = [b for b in (1, 4, 16, 64, 256, 1024, 4096) if b <= args.max_batch] if args.max_batch else None
        bench_scale(
            (names or ["close_grill"])[0],
            counts,
            batches=batches,
            sequential_sample=args.sequential_sample,
            budget=args.budget or None,
            out_dir=Path(args.out) if args.out else None,
            parts=args.parts or PARTS,
            schedules=args.schedules or ("lockstep", "hops"),
            method=args.methods[0] if args.methods else None,
        )
        return 0
    if args.what == "library":
        from ros_difftransfer.experiments.library_bench import N_TARGETS, bench_library

        if args.methods and len(args.methods) > 1:
            raise ValueError(
                f"bench library measures one method at a time, got {len(args.methods)}: {' '.join(args.methods)}"
            )
        bench_library(
            names or list(PAPER_TASKS),
            N_TARGETS if args.targets is None else args.targets,
            method=args.methods[0] if args.methods else None,
            out_dir=Path(args.out) if args.out else None,
        )
        return 0
    from ros_difftransfer.experiments import benchmark  # the node benchmarks' interfaces: not for paper

    if args.what == "via-ros":
        return benchmark.main(args.what, names or list(KITCHEN_TASKS), out=args.out, targets=args.targets)
    return benchmark.main(
        args.what,
        names or list(TASK_NAMES),
        args.seeds,
        jobs=args.jobs,
        out=args.out,
        methods=tuple(args.methods or ()),
    )


def add_bench(sub: Any) -> None:
    from ros_difftransfer.methods import method_names

    s = sub.add_parser("bench", help="benchmarks that print figures")
    s.add_argument(
        "what",
        choices=("core", "library", "nodes", "paper", "physics", "scale", "via-ros"),
        help="core: simulator figures; nodes: cost through the nodes; paper: the held-out protocol; "
        "via-ros: default and random targets through the nodes (default: the kitchen tasks); "
        "physics: MJX against C, gradients against finite differences, ms per rollout "
        "(default: the kitchen tasks); scale: batching (gradient batches, whole transfers, "
        "targets per minute); library: a stream of random targets with the library of solved "
        "transfers and without (default: the paper's tasks)",
    )
    s.add_argument("--tasks", nargs="*", choices=TASK_NAMES)
    s.add_argument("--seeds", type=int, default=5, help="seeds of the stochastic methods (paper)")
    s.add_argument(
        "--first-seed",
        type=int,
        default=0,
        help="run seeds from this one up (paper; machines sharing a protocol take seed ranges)",
    )
    s.add_argument(
        "--methods",
        nargs="*",
        choices=method_names(),
        default=None,
        help="(paper; default: all) the method of the transfers (scale, library: one; default: the default)",
    )
    s.add_argument("--jobs", type=int, default=None, help="parallel processes (paper; default: cores / 2)")
    s.add_argument(
        "--targets",
        type=int,
        default=None,
        help="random targets per task, plus the hard one (paper; default 20); random targets (via-ros; "
        "default 2); targets per stream (library; default 100)",
    )
    s.add_argument("--limit", type=int, default=None, help="run at most this many jobs, then render (paper)")
    s.add_argument(
        "--checkpoints",
        default=None,
        help="(paper) a folder where each run keeps its last accepted sub-task, so that a protocol call cut "
        "short (a time limit, a kill) and run again goes on with its runs where they were",
    )
    s.add_argument("--render-only", action="store_true", help="only render results/README.md (paper)")
    s.add_argument(
        "--retrace",
        action="store_true",
        help="instead, run again the recorded kitchen runs (default: the default method's) whose judges "
        "part by every contact or other joints and whose record predates the struck bodies, into "
        "results/kitchen_traces.jsonl (paper; render after with --render-only)",
    )
    s.add_argument(
        "--landscapes",
        action="store_true",
        help="instead, the Q landscape per task: a diff-transfer-paper run to its hard target, "
        "results/landscape_<task>.png (paper)",
    )
    s.add_argument(
        "--out",
        default=None,
        help="the runs file (paper; default: results/paper_runs.jsonl); the "
        "directory of scale_<backend>.json/.md (scale) or "
        "library_<backend>.json/.md (library; default: results/)",
    )
    s.add_argument("--many", type=int, nargs="*", default=[1, 16], help="target counts (scale; default: 1 16)")
    s.add_argument("--with-256", action="store_true", help="also 256 targets (scale; long on a CPU)")
    s.add_argument(
        "--schedules",
        nargs="+",
        choices=("lockstep", "hops"),
        default=None,
        help="batched schedules of the targets part (scale; default: both)",
    )
    s.add_argument(
        "--parts",
        nargs="+",
        choices=("rollouts", "gradients", "transfer", "targets"),
        default=None,
        help="what to measure (scale; default: all; a subset keeps the file's other parts)",
    )
    s.add_argument(
        "--max-batch",
        type=int,
        default=0,
        help="largest gradient batch B (scale; default: 256 on a CPU, 4096 on a GPU)",
    )
    s.add_argument(
        "--sequential-sample",
        type=int,
        default=0,
        help="sequential runs measured per target count, spread over its targets (scale; default: 16)",
    )
    s.add_argument("--budget", type=int, default=0, help="iterations per target (scale; default: the method's)")
    task_files_option(s, "also bench the task in this YAML file")
    s.set_defaults(fn=cmd_bench)
