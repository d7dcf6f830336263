"""Typed reads of a YAML file's fields (numbers, angles in "N deg", vectors, Δs, mappings): every
failure is a :class:`TaskFileError` naming the file and the field."""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ros_difftransfer.tasks.types import DEG, DELTA_NAMES


class TaskFileError(ValueError):
    """A task file that does not make a task: the message names the file and the field."""


class Fields:
    """Typed reads of one YAML file's fields; every failure is a TaskFileError naming the field."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def error(self, name: str, problem: str) -> TaskFileError:
        return TaskFileError(f"{self.path}: field '{name}': {problem}")

    def number(self, value: Any, name: str, *, angle: bool = False) -> float:
        """A finite number; with `angle`, also a string "N deg" (N degrees, in radians)."""
        if angle and isinstance(value, str):
            m = re.fullmatch(r"\s*([-+]?[0-9.]+(?:[eE][-+]?[0-9]+)?)\s*deg\s*", value)
            if m is None:
                raise self.error(name, f'must be a number in radians or a string like "15 deg", got {value!r}')
            return float(m.group(1)) * DEG
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.error(name, f"must be a finite number, got {value!r}")
        return float(value)

    def positive(self, value: Any, name: str) -> float:
        v = self.number(value, name)
        if v <= 0:
            raise self.error(name, f"must be > 0, got {value!r}")
        return v

    def integer(self, value: Any, name: str, low: int = 1) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise self.error(name, f"must be a whole number >= {low}, got {value!r}")
        return int(value)

    def text(self, value: Any, name: str) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.error(name, f"must be a non-empty string, got {value!r}")
        return value.strip()

    def vector(self, value: Any, name: str, n: int, *, angles: Iterable[int] = ()) -> tuple[float, ...]:
        """`n` numbers; those at the indices in `angles` may be written "N deg"."""
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise self.error(name, f"must be a list of {n} numbers, got {value!r}")
        angles = set(angles)
        return tuple(self.number(v, f"{name}[{i}]", angle=i in angles) for i, v in enumerate(value))

    def delta(self, value: Any, name: str) -> tuple[float, ...]:
        """A Δs: dx dy dz in metres, droll dpitch dyaw in radians or "N deg"."""
        if not isinstance(value, (list, tuple)) or len(value) != 6:
            raise self.error(name, f"must be 6 values ({' '.join(DELTA_NAMES)}), got {value!r}")
        return tuple(self.number(v, f"{name}.{DELTA_NAMES[i]}", angle=i >= 3) for i, v in enumerate(value))

    def mapping(self, value: Any, name: str, keys: Iterable[str], required: Iterable[str] = ()) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.error(name, f"must be a mapping, got {value!r}")
        keys = tuple(keys)
        for key in value:
            if key not in keys:
                raise self.error(f"{name}.{key}", f"unknown field (known: {', '.join(keys)})")
        for key in required:
            if key not in value:
                raise self.error(f"{name}.{key}", "missing")
        return value
