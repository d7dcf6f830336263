"""`difftransfer demo` and `maml-train`: the main job on its embedded default, and the training of the
MAML baseline's checkpoint."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ros_difftransfer.cli.common import UserError, task_choice, task_of
from ros_difftransfer.cli.transfer import print_result, run_one


def cmd_demo(args: argparse.Namespace) -> int:
    """The main job: bring the three nodes up, request a transfer by the Transfer action (its
    feedback shown per hop), print it, stop; then a video and a plot of its result bag."""
    from ros_difftransfer.tasks import get_task

    task = get_task("close_grill")
    print(f"Diff-Transfer on {task.name} to its default target: {task.description}", flush=True)
    ns = argparse.Namespace(
        task=task.name,
        delta=list(task.hard_target),
        method="diff-transfer",
        seed=0,
        budget=0,
        source=None,
        out=args.out,
        json=False,
        via_ros=not args.in_process,
        timeout=1800.0,
    )
    if args.in_process:
        out = run_one(ns)
    else:
        from ros_difftransfer.nodes.supervisor import start

        with start(ready_timeout=None) as nodes:
            print(
                f"nodes ready in {nodes.wait_ready(900.0):.1f} s; requesting the transfer by the Transfer action",
                flush=True,
            )
            out = run_one(ns)
    print_result(out)
    if out.get("bag"):
        _pictures(Path(out["bag"]))
    return 0 if out["success"] else 1


def _pictures(bag: Path) -> None:
    """A video (MP4: a GIF of a whole replay is 20 times larger) and a plot of a result bag next to
    it, their paths printed; a one-line note instead of the video where this machine cannot render."""
    from ros_difftransfer.views.plot import plot_bag
    from ros_difftransfer.views.render import RenderError, render_bag

    try:
        print(f"  video      {render_bag(bag, bag.with_name(bag.name + '.mp4'))}", flush=True)
    except RenderError as exc:
        print(f"  video      not made: {exc}", flush=True)
    print(f"  plot       {plot_bag(bag)}", flush=True)


def cmd_maml_train(args: argparse.Namespace) -> int:
    """Meta-train the MAML baseline's policy of one task and save its checkpoint."""
    import time

    from ros_difftransfer.engine.demos import load_source
    from ros_difftransfer.methods.maml.checkpoint import checkpoint_path, write_readme
    from ros_difftransfer.methods.maml.config import MAMLConfig
    from ros_difftransfer.methods.maml.train import meta_train
    from ros_difftransfer.search.local_solver import LocalSolver
    from ros_difftransfer.sim.simulator import get_simulator
    from ros_difftransfer.tasks import get_task

    task = get_task(task_of(args))
    if args.epochs < 1 or args.max_minutes < 0 or args.every < 1:
        raise UserError(
            f"difftransfer maml-train: --epochs and --every must be >= 1 and --max-minutes >= 0, got "
            f"{args.epochs}, {args.every} and {args.max_minutes}"
        )
    config = MAMLConfig(epochs=args.epochs)
    out = args.out or checkpoint_path(task.name)
    clock: dict[str, float] = {}

    def on_epoch(epoch: int, meta: float, inner: float) -> None:
        now = time.perf_counter()
        clock.setdefault("first", now)
        per_epoch = (now - clock["first"]) / (epoch - 1) if epoch > 1 else now - clock["start"]
        if epoch == 1 or epoch % args.every == 0 or epoch == config.epochs:
            print(
                f"{task.name} epoch {epoch}/{config.epochs}  meta-loss {meta:.4g}  before adaptation {inner:.4g}  "
                f"{per_epoch:.2f} s/epoch{' (with compiling)' if epoch == 1 else ''}",
                flush=True,
            )

    def out_of_time() -> bool:
        return (
            args.max_minutes > 0 and "first" in clock and time.perf_counter() - clock["first"] > 60 * args.max_minutes
        )

    print(
        f"{task.name}: meta-training for {config.epochs} epochs"
        + (f" or {args.max_minutes:g} minutes after the first (compiling) epoch" if args.max_minutes else "")
        + f", checkpoint {out}",
        flush=True,
    )
    clock["start"] = time.perf_counter()
    ckpt = meta_train(
        task,
        load_source(task),
        LocalSolver(get_simulator(task), knots=config.knots),
        config,
        save_to=out,
        on_epoch=on_epoch,
        should_stop=out_of_time,
        stop_reason=f"time limit: {args.max_minutes:g} minutes after the first epoch",
    )
    print(
        f"{task.name}: {ckpt.epochs} epochs in {ckpt.wall_s:.0f} s{f' ({ckpt.stopped})' if ckpt.stopped else ''}, "
        f"meta-loss {ckpt.meta_loss[0] if ckpt.meta_loss else float('nan'):.4g} -> "
        f"{ckpt.meta_loss[-1] if ckpt.meta_loss else float('nan'):.4g}; {out}",
        flush=True,
    )
    print(f"wrote {write_readme(Path(out).parent)}")
    return 0


def add_demo(sub: Any) -> None:
    s = sub.add_parser("demo", help="the main job: Diff-Transfer on Close Grill to its default target, via the nodes")
    s.add_argument("--out", type=Path, default=None, help="directory for the result bag (with --in-process)")
    s.add_argument("--in-process", action="store_true", help="run the library in this process, without ROS")
    s.set_defaults(fn=cmd_demo)


def add_maml_train(sub: Any) -> None:
    s = sub.add_parser("maml-train", help="meta-train the MAML baseline's policy of a task (results/maml/<task>.pt)")
    task_choice(s, "meta-train")
    s.add_argument("--epochs", type=int, default=1000, help="meta-training epochs (the paper's 1000)")
    s.add_argument(
        "--max-minutes",
        type=float,
        default=0.0,
        help="stop after this many minutes of training, not counting the first (compiling) epoch, "
        "and save the epochs run (0: no limit)",
    )
    s.add_argument("--every", type=int, default=10, help="print a line every this many epochs")
    s.add_argument(
        "--out",
        type=Path,
        default=None,
        help="checkpoint file (default: results/maml/<task>.pt, or $DIFFTRANSFER_MAML_DIR/<task>.pt)",
    )
    s.set_defaults(fn=cmd_maml_train)
