"""Targets from a file (`transfer-many --targets FILE`): one Δs a line, every row checked."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ros_difftransfer.tasks import Task, validate_delta


@dataclass(frozen=True)
class TargetRows:
    """Targets read from a file: the good rows (with their line numbers) and one message per bad row."""

    targets: list[np.ndarray]
    lines: list[int]
    problems: list[str]


def read_targets(path: str | Path, task: Task) -> TargetRows:
    """The targets in `path`: one Δs per line, 6 numbers (dx dy dz [m] droll dpitch dyaw [rad])
    separated by commas and/or whitespace; blank lines and `#` comments are skipped. A row that
    is not 6 finite numbers inside the task's bounds is reported as ``FILE:LINE: why`` and
    skipped; FileNotFoundError when the file does not exist."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"target file {path} does not exist")
    targets, lines, problems = [], [], []
    for number, raw in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        text = raw.split("#", 1)[0].strip()
        if not text:
            continue
        words = [w for w in re.split(r"[,\s]+", text) if w]
        try:
            values = [float(w) for w in words]
        except ValueError:
            problems.append(f"{path}:{number}: not 6 numbers: {raw.strip()!r}")
            continue
        try:
            targets.append(validate_delta(task, values))
            lines.append(number)
        except ValueError as exc:
            problems.append(f"{path}:{number}: {exc}")
    return TargetRows(targets, lines, problems)
