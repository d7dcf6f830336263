"""`difftransfer library list|info|prune`, and the `--library PATH` / `--no-library` options of
`transfer` and `transfer-many`: the library of solved transfers (:mod:`ros_difftransfer.transfer.library`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ros_difftransfer.cli.common import Parser, UserError, print_json
from ros_difftransfer.tasks import DEG

_WHERE = "$DIFFTRANSFER_LIBRARY, else $XDG_DATA_HOME/ros_difftransfer/library.sqlite3 (~/.local/share/...)"


def add_library_options(s: argparse.ArgumentParser) -> None:
    """`--library PATH` and `--no-library` of a command that runs transfers."""
    which = s.add_mutually_exclusive_group()
    which.add_argument(
        "--library",
        type=Path,
        default=None,
        metavar="PATH",
        help=f"the library of solved transfers to start from and add to (default: {_WHERE})",
    )
    which.add_argument(
        "--no-library", action="store_true", help="start from the source demonstration and add nothing to a library"
    )


def run_library(args: argparse.Namespace, command: str) -> Path | None:
    """The library a transfer in this process uses (None: none); refused with --via-ros, where the
    planner's `library_path` and `use_library` parameters decide."""
    from ros_difftransfer.transfer.library import library_for

    given, off = getattr(args, "library", None), bool(getattr(args, "no_library", False))
    if getattr(args, "via_ros", False):
        if given is not None or off:
            raise UserError(
                f"difftransfer {command}: --library and --no-library apply in this process; with "
                "--via-ros set the planner's library_path and use_library parameters"
            )
        return None
    return library_for(given, use=not off)


def _path(args: argparse.Namespace) -> Path:
    """The library file a `library` command reads: --library, else the default; it must exist."""
    from ros_difftransfer.transfer.library import ENV_VAR, default_path

    path = args.library or default_path()
    if path is None:
        raise UserError(
            f"difftransfer library: the default library is turned off ({ENV_VAR}=off); give one with --library PATH"
        )
    if not Path(path).expanduser().is_file():
        raise UserError(f"difftransfer library: no library at {path} yet (the first successful transfer makes it)")
    return Path(path).expanduser()


def cmd_library(args: argparse.Namespace) -> int:
    from ros_difftransfer.transfer.library import open_library

    with open_library(_path(args)) as lib:
        if args.library_command == "list":
            entries = list(lib.entries(task=args.task))
            if args.json:
                print_json({"library": str(lib.path), "entries": [e.to_json() for e in entries]})
            else:
                _print_entries(entries)
        elif args.library_command == "info":
            info = lib.info()
            if args.json:
                print_json(info.to_json())
            else:
                print(f"library  {info.path}")
                print(f"size     {info.size_bytes / 1024:.1f} KiB (schema {info.schema_version})")
                print(f"entries  {sum(info.entries.values())}")
                for task, n in info.entries.items():
                    print(f"  {task:<24} {n}")
        else:
            if args.task is None and args.older_than is None and args.keep is None:
                raise UserError(
                    "difftransfer library prune: give --task, --older-than or --keep (to empty the "
                    f"library, delete {lib.path})"
                )
            deleted = lib.prune(task=args.task, older_than_days=args.older_than, keep=args.keep)
            print(f"deleted {deleted} entr{'y' if deleted == 1 else 'ies'}; {lib.count()} left in {lib.path}")
    return 0


def _print_entries(entries: list[Any]) -> None:
    if not entries:
        print("no entries", file=sys.stderr)
        return
    print(
        f"{'id':>5}  {'task':<20} {'created (UTC)':<20} {'dx':>7} {'dy':>7} {'dz':>7} {'yaw°':>6} "
        f"{'N':>5} {'d':>8}  method  shape σ (m)"
    )
    for e in entries:
        d = e.delta
        print(
            f"{e.id:>5}  {e.key.task:<20} {e.created[:19]:<20} {d[0]:+7.3f} {d[1]:+7.3f} {d[2]:+7.3f} "
            f"{d[5] / DEG:+6.1f} {e.iterations:>5} {e.distance:>8.3g}  {e.method}"
            + ("  " + " ".join(f"{v:+.3f}" for v in d[6:]) if d.size > 6 else "")
        )


def add_library(sub: Any) -> None:
    s = sub.add_parser("library", help="show and trim the library of solved transfers that runs start from")
    which = s.add_subparsers(dest="library_command", required=True, parser_class=Parser)

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--library", type=Path, default=None, metavar="PATH", help=f"the library file (default: {_WHERE})"
        )
        p.set_defaults(fn=cmd_library)

    listing = which.add_parser("list", help="every entry, oldest first: task, when, Δs, N, d, method")
    listing.add_argument("--task", default=None, help="only this task's entries")
    listing.add_argument("--json", action="store_true", help="one JSON object with every entry")
    common(listing)
    info = which.add_parser("info", help="the file, its size and the entries per task")
    info.add_argument("--json", action="store_true", help="one JSON object")
    common(info)
    prune = which.add_parser("prune", help="delete entries that match every criterion given, then vacuum")
    prune.add_argument("--task", default=None, help="only this task's entries")
    prune.add_argument("--older-than", type=float, default=None, metavar="DAYS", help="entries made over DAYS days ago")
    prune.add_argument("--keep", type=int, default=None, metavar="K", help="all but the newest K entries of each task")
    common(prune)
