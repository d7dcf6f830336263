"""Targets from a file (`transfer-many --targets FILE`): one task point a line, every row checked.

A row is Δs (6 numbers), or for a shape task Δs then its shape parameters' values in the task's
order (6 + k). A file may name its columns in a first row of words instead (`dx dy dz droll
dpitch dyaw standoff length`, or only some of them: `standoff length` for shape-only targets);
a column it does not name is 0 (the source pose, the source shape)."""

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


def _number(word: str) -> bool:
    try:
        float(word)
    except ValueError:
        return False
    return True


def _header(path: Path, number: int, words: list[str], task: Task) -> list[int]:
    """The task-point index of each column a header row names; ValueError naming a column that
    is not one of the task's, or one named twice."""
    names = task.point_names
    columns: list[int] = []
    for word in words:
        if word not in names:
            raise ValueError(f"{path}:{number}: column {word!r} is not one of task {task.name}'s: {' '.join(names)}")
        if names.index(word) in columns:
            raise ValueError(f"{path}:{number}: column {word!r} is named twice")
        columns.append(names.index(word))
    return columns


def read_targets(path: str | Path, task: Task) -> TargetRows:
    """The targets in `path`: one task point per line, numbers separated by commas and/or
    whitespace (dx dy dz [m] droll dpitch dyaw [rad], then a shape task's parameters in its
    units), or the columns a first row of names says (see the module docstring); blank lines
    and `#` comments are skipped. A row that is not the right count of finite numbers inside the
    task's bounds is reported as ``FILE:LINE: why`` and skipped; FileNotFoundError when the file
    does not exist, ValueError for a header naming an unknown column."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"target file {path} does not exist")
    targets, lines, problems = [], [], []
    columns: list[int] | None = None
    first = True
    count = "6" if not task.shape else f"6 or {task.dim}"
    for number, raw in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        text = raw.split("#", 1)[0].strip()
        if not text:
            continue
        words = [w for w in re.split(r"[,\s]+", text) if w]
        if first and not any(map(_number, words)) and any(w in task.point_names for w in words):
            columns = _header(path, number, words, task)
            first = False
            continue
        first = False
        try:
            values = [float(w) for w in words]
        except ValueError:
            want = f"{len(columns)} numbers" if columns is not None else f"{count} numbers"
            problems.append(f"{path}:{number}: not {want}: {raw.strip()!r}")
            continue
        try:
            if columns is not None:
                if len(values) != len(columns):
                    names = " ".join(task.point_names[c] for c in columns)
                    raise ValueError(f"a row must have {len(columns)} values ({names}), got {len(values)}")
                point = np.zeros(task.dim)
                point[columns] = values
                values = list(point)
            targets.append(validate_delta(task, values))
            lines.append(number)
        except ValueError as exc:
            problems.append(f"{path}:{number}: {exc}")
    return TargetRows(targets, lines, problems)
