"""What every command group shares: the user's-error exception and parser, JSON output, the task a
command names."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any, NoReturn


class UserError(Exception):
    """An error in the user's input: reported as one line, exit status 2."""


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UserError(f"{self.prog}: {message}")


def _json_default(o: Any) -> Any:
    if hasattr(o, "tolist"):
        return o.tolist()
    return str(o)


def print_json(obj: dict[str, Any]) -> None:
    print(json.dumps(obj, default=_json_default, allow_nan=True))


def task_of(args: argparse.Namespace) -> str:
    """The task a command names: --task, else the last --task-file's (registered by main)."""
    return args.task or args.loaded_tasks[-1].name


def task_files_option(s: argparse.ArgumentParser, text: str = "a task YAML file whose task the bag is of") -> None:
    s.add_argument("--task-file", dest="task_files", action="append", type=Path, default=[], help=text)


def node_keys() -> str:
    """The launched nodes' keys, as the help names them."""
    from ros_difftransfer.nodes.spec import LAUNCHED

    return ", ".join(n.key for n in LAUNCHED)


def task_choice(s: argparse.ArgumentParser, verb: str) -> None:
    """`--task NAME` or `--task-file FILE` (one of them required): the task a command `verb`s."""
    from ros_difftransfer.tasks import TASK_NAMES

    which = s.add_mutually_exclusive_group(required=True)
    which.add_argument("--task", choices=TASK_NAMES)
    which.add_argument(
        "--task-file",
        dest="task_files",
        action="append",
        type=Path,
        default=[],
        help=f"a task YAML file (README: Your own task): {verb} that task",
    )
