"""`difftransfer`: the command line of ros_difftransfer.

Every failure caused by the user's input ends with one line on stderr saying what was wrong,
and a non-zero exit status. One module per command group (transfer, demo, bags, nodes, tasks,
bench, library); this one only builds the parser from theirs and dispatches. Each command imports
what it runs inside its own function, so that listing tasks, ``--help`` or a refused Δs loads
neither JAX nor torch, and a ``--via-ros`` client loads rclpy but no simulator.
"""

from __future__ import annotations

import argparse
import sys

from ros_difftransfer.cli import bags, bench, demo, library, nodes, tasks, transfer
from ros_difftransfer.cli.common import Parser, UserError

__all__ = ["UserError", "build_parser", "main", "parse_args"]

#: The commands in the order `difftransfer --help` lists them, each with its group's parser.
COMMANDS = (
    demo.add_demo,
    transfer.add_transfer,
    transfer.add_transfer_many,
    bags.add_verify,
    tasks.add_tasks,
    tasks.add_demos,
    nodes.add_up,
    nodes.add_graph,
    nodes.add_run,
    bags.add_bag,
    bench.add_bench,
    demo.add_maml_train,
    bags.add_render,
    library.add_library,
)


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="difftransfer", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for add in COMMANDS:
        add(sub)
    p.plot_kinds = bags.add_plot(sub)  # type: ignore[attr-defined]  # parse_args puts PLOT_DEFAULT before a bag
    return p


def parse_args(argv: list[str] | None, parser: argparse.ArgumentParser | None = None) -> argparse.Namespace:
    """Parse the command line; `plot BAG` means `plot bag BAG`, so that `plot KIND ...` can name other
    plots (a subparser of `plot`) beside it."""
    parser = parser or build_parser()
    words = list(sys.argv[1:] if argv is None else argv)
    if (
        words
        and words[0] == "plot"
        and (
            len(words) == 1
            or words[1] not in parser.plot_kinds.choices  # type: ignore[attr-defined]
            and words[1] not in ("-h", "--help")
        )
    ):
        words.insert(1, bags.PLOT_DEFAULT)
    return parser.parse_args(words)


def main(argv: list[str] | None = None) -> int:
    try:
        args = parse_args(argv)
        from ros_difftransfer.engine.task_files import register_task_files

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
