"""`difftransfer verify`, `bag info|reindex|play`, `render` and `plot`: what is in a bag, replayed, drawn, sent."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ros_difftransfer.cli.common import Parser, UserError, print_json, task_files_option

if TYPE_CHECKING:
    from ros_difftransfer.bags import ActionRecord
    from ros_difftransfer.tasks import Task

#: The plot that `plot BAG` makes (`plot bag BAG`); other plots are other words after `plot`.
PLOT_DEFAULT = "bag"


def _given(args: argparse.Namespace, *names: str) -> dict[str, Any]:
    """A command's options `names` by name: the keywords of the function it calls, which its
    parser's dests are named after."""
    return {name: getattr(args, name) for name in names}


def cmd_verify(args: argparse.Namespace) -> int:
    from ros_difftransfer.bags import read_actions
    from ros_difftransfer.engine.replay import replay
    from ros_difftransfer.engine.scene import scene_facts
    from ros_difftransfer.tasks import get_task

    if args.perturb is None and (args.seed is not None or args.min_rate is not None):
        raise UserError("difftransfer verify: --seed and --min-rate belong to a sweep: add --perturb [N]")
    rec = read_actions(args.bag)
    task = get_task(rec.task)
    if args.perturb is not None:
        return _verify_perturbed(args, rec, task, rec.scene_sha256 == scene_facts(task).sha256)
    rep = replay(
        task,
        rec.actuator_targets,
        rec.delta,
        rec.initial_qpos,
        rec.initial_qvel,
        solver_iterations=args.solver_iterations,
    )
    out = {
        "bag": str(args.bag),
        "task": rec.task,
        "delta": rec.delta.tolist(),
        "distance": rep.distance,
        "distance_unit": task.unit,
        "success": rep.success,
        "scene_matches": rec.scene_sha256 == scene_facts(task).sha256,
    }
    out |= _shape_of(task, rec)
    if args.json:
        print_json(out)
    else:
        print(
            f"{rec.task}: d = {rep.distance:.4g} {task.unit}, success {rep.success}"
            + _shape_words(out)
            + ("" if out["scene_matches"] else "  (warning: the scene file changed since this bag was written)")
        )
    return 0 if rep.success else 1


def _shape_of(task: Task, rec: ActionRecord) -> dict[str, Any]:
    """A shape task's target shape as the bag's actions record it ({} for a pose task): the
    replay is on that shape's exact model."""
    from ros_difftransfer.engine.shape import sigma_of

    if not task.shape:
        return {}
    sigma = sigma_of(task, rec.delta)
    return {"shape": {name: float(v) for name, v in zip(task.shape_names, sigma, strict=True)}}


def _shape_words(out: dict[str, Any]) -> str:
    shape = out.get("shape")
    return "" if not shape else "  on shape " + " ".join(f"{k} {v:+.3f}" for k, v in shape.items())


def _verify_perturbed(args: argparse.Namespace, rec: ActionRecord, task: Task, scene_matches: bool) -> int:
    """`verify --perturb`: the bag's actions over a seeded sweep of perturbed models (`engine.perturb`);
    exit 0 when the nominal replay passes and at least --min-rate of the samples do."""
    from ros_difftransfer.engine.perturb import MIN_RATE, sweep

    min_rate = MIN_RATE if args.min_rate is None else args.min_rate
    if not 0.0 <= min_rate <= 1.0:
        raise UserError(f"difftransfer verify: --min-rate must be within [0, 1], got {min_rate}")
    result = sweep(
        task,
        rec.actuator_targets,
        rec.delta,
        args.perturb,
        0 if args.seed is None else args.seed,
        robot_q0=rec.initial_qpos,
        robot_qd0=rec.initial_qvel,
        solver_iterations=args.solver_iterations,
    )
    if args.json:
        head = {"bag": str(args.bag), "delta": rec.delta.tolist(), "scene_matches": scene_matches}
        print_json(head | _shape_of(task, rec) | result.summary(min_rate) | {"rows": result.rows()})
    else:
        print(result.describe(min_rate) + _shape_words(_shape_of(task, rec)))
        if not scene_matches:
            print("  (warning: the scene file changed since this bag was written)")
    return 0 if result.passes(min_rate) else 1


def cmd_bag_info(args: argparse.Namespace) -> int:
    from ros_difftransfer.bags import bag_info, format_bag_info

    info = bag_info(args.bag)
    print_json(info) if args.json else print(format_bag_info(info))
    return 0


def cmd_bag_reindex(args: argparse.Namespace) -> int:
    from ros_difftransfer.bags import reindex

    result = reindex(args.bag)
    if args.json:
        print_json(
            {
                "bag": str(result.path),
                "changed": result.changed,
                "message_count": result.message_count,
                "counts": result.counts,
                "dropped_bytes": result.dropped_bytes,
                "backup": str(result.backup) if result.backup else None,
            }
        )
    else:
        print(result.describe())
    return 0


def cmd_bag_play(args: argparse.Namespace) -> int:
    from ros_difftransfer.nodes.player_node import format_result, play

    out = play(
        args.bag, **_given(args, "rate", "loop", "topics", "execute", "timeout", "remap", "wait_for_subscribers")
    )
    print_json(out) if args.json else print(format_result(out))
    return 0 if out.get("success", True) else 1


def cmd_render(args: argparse.Namespace) -> int:
    from ros_difftransfer.views.render import default_render_path, render_bag

    out = render_bag(
        args.bag, args.out or default_render_path(args.bag), **_given(args, "width", "height", "fps", "frame")
    )
    print(out)
    return 0


def cmd_plot_bag(args: argparse.Namespace) -> int:
    from ros_difftransfer.views.plot import plot_bag

    print(plot_bag(args.bag, args.out))
    return 0


def cmd_plot_landscape(args: argparse.Namespace) -> int:
    from ros_difftransfer.experiments.landscape import plot_landscape

    print(plot_landscape(args.bag, args.out, resolution=args.resolution))
    return 0


def add_verify(sub: Any) -> None:
    s = sub.add_parser("verify", help="replay a result bag in C MuJoCo and report d")
    s.add_argument("bag", type=Path)
    s.add_argument("--json", action="store_true")
    s.add_argument("--solver-iterations", type=int, default=None, help="override the MJCF's solver iterations")
    s.add_argument(
        "--perturb",
        type=int,
        nargs="?",
        const=32,
        default=None,
        metavar="N",
        help="replay over a seeded sweep of N perturbed models (default 32; sample 0 unperturbed): friction, "
        "masses, servo gains, the object's pose, the physics step; print the success rate and d's spread",
    )
    s.add_argument("--seed", type=int, default=None, help="the sweep's seed (default 0)")
    s.add_argument(
        "--min-rate",
        type=float,
        default=None,
        metavar="R",
        help="a sweep exits 0 when the nominal replay and at least R of the samples succeed (default 0.9; "
        "a kitchen task's: by the benchmark's judge)",
    )
    task_files_option(s)
    s.set_defaults(fn=cmd_verify)


def add_bag(sub: Any) -> None:
    s = sub.add_parser("bag", help="rosbag2 MCAP bags: info, play, reindex")
    bag = s.add_subparsers(dest="bag_command", required=True, parser_class=Parser)
    b = bag.add_parser("info", help="topics, types, counts and duration, like `ros2 bag info`")
    b.add_argument("bag", type=Path)
    b.add_argument("--json", action="store_true")
    b.set_defaults(fn=cmd_bag_info)
    b = bag.add_parser(
        "reindex", help="rebuild a bag whose writer died (its .mcap and metadata.yaml), like `ros2 bag reindex`"
    )
    b.add_argument("bag", type=Path)
    b.add_argument("--json", action="store_true")
    b.set_defaults(fn=cmd_bag_reindex)
    b = bag.add_parser("play", help="republish a bag with its recorded timing, or --execute its actions")
    b.add_argument("bag", type=Path)
    b.add_argument("--rate", type=float, default=1.0)
    b.add_argument("--loop", action="store_true")
    b.add_argument("--topics", nargs="*", default=None)
    b.add_argument(
        "--remap",
        nargs="+",
        default=[],
        metavar="FROM:=TO",
        help="publish bag topic FROM as TO, e.g. /difftransfer/joint_trajectory:=/arm_controller/joint_trajectory",
    )
    b.add_argument(
        "--wait-subscribers",
        dest="wait_for_subscribers",
        type=int,
        default=0,
        metavar="N",
        help="first wait (up to --timeout) until every played topic has N subscribers, e.g. a controller",
    )
    b.add_argument("--execute", action="store_true", help="send the recorded actions to the sim node, report d")
    b.add_argument("--timeout", type=float, default=120.0)
    b.add_argument("--json", action="store_true")
    b.set_defaults(fn=cmd_bag_play)


def add_render(sub: Any) -> None:
    s = sub.add_parser("render", help="video (.mp4, .gif) or frame (.png) of a result bag's source and final replays")
    s.add_argument("bag", type=Path)
    s.add_argument("--out", type=Path, default=None, help="FILE.mp4, FILE.gif or FILE.png (default: <bag>.gif)")
    s.add_argument("--width", type=int, default=320, help="pixels per panel (even)")
    s.add_argument("--height", type=int, default=240, help="pixels (even)")
    s.add_argument("--fps", type=float, default=25.0, help="video frames per second of replay time")
    s.add_argument("--frame", type=int, default=None, help="the control step a .png shows (default: the last)")
    task_files_option(s)
    s.set_defaults(fn=cmd_render)


def add_plot(sub: Any) -> Any:
    """The `plot` command's parser; its subparsers of plot kinds (`parse_args` reads them)."""
    s = sub.add_parser("plot", help="plots of a result bag (PNG): `plot BAG`, or `plot KIND ...`")
    kinds = s.add_subparsers(dest="plot_kind", required=True, parser_class=Parser, metavar="KIND")
    b = kinds.add_parser(
        PLOT_DEFAULT,
        help="object joint over time, the path of sub-tasks, per-hop loss and iterations (what `plot BAG` does)",
    )
    b.add_argument("bag", type=Path)
    b.add_argument("--out", type=Path, default=None, help="FILE.png (default: <bag>_plot.png)")
    task_files_option(b)
    b.set_defaults(fn=cmd_plot_bag)
    b = kinds.add_parser(
        "landscape",
        help="the run's fine-tuned Q over translation x orientation between source "
        "and target, with its path (runs of diff-transfer, diff-transfer-paper, "
        "lambda0)",
    )
    b.add_argument("bag", type=Path)
    b.add_argument("--out", type=Path, default=None, help="FILE.png (default: <bag>_landscape.png)")
    b.add_argument("--resolution", type=int, default=61, help="grid points per axis")
    task_files_option(b)
    b.set_defaults(fn=cmd_plot_landscape)
    return kinds
