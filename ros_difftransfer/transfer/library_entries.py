"""What the library of solved transfers stores and finds: an entry, the key it is found by, and where
the user's library file is (:mod:`.library` is the store itself)."""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from ros_difftransfer.engine.scene import scene_facts
from ros_difftransfer.tasks import Task

#: The environment variable naming the library file; ``off`` turns the default library off.
ENV_VAR = "DIFFTRANSFER_LIBRARY"
OFF = "off"
TIME_FORMAT = "%Y-%m-%dT%H:%M:%S.%fZ"  # UTC, fixed width: text order is time order


class LibraryError(RuntimeError):
    """A library file that cannot be used (not a library, a newer schema, unwritable): the message
    names the file and what to do."""


def default_path() -> Path | None:
    """The user's library: ``$DIFFTRANSFER_LIBRARY`` if set (``off``: none, so None), else
    ``$XDG_DATA_HOME/ros_difftransfer/library.sqlite3`` (``~/.local/share`` when that is unset
    or not absolute, as the XDG spec says)."""
    env = os.environ.get(ENV_VAR, "").strip()
    if env.lower() == OFF:
        return None
    if env:
        return Path(env).expanduser()
    data = os.environ.get("XDG_DATA_HOME", "").strip()
    base = Path(data) if data and Path(data).is_absolute() else Path.home() / ".local" / "share"
    return base / "ros_difftransfer" / "library.sqlite3"


def library_for(given: str | Path | None, use: bool = True) -> Path | None:
    """The library file a run uses: `given`, else the user's (:func:`default_path`); None when
    libraries are off for it (`use` false, or the default turned off)."""
    if not use:
        return None
    return Path(given).expanduser() if given else default_path()


def utc_now() -> str:
    """Now, as the library stores times (UTC ISO 8601, microseconds, a Z)."""
    return datetime.now(timezone.utc).strftime(TIME_FORMAT)


@dataclass(frozen=True)
class Key:
    """What must match for an entry to be used: the task, its scene's and task file's identity,
    and the robot. `task_file` is '' for a built-in task; `task_sha256` hashes the task file's
    bytes (a built-in's too), so an edited task does not reuse answers to the old one."""

    task: str
    scene_sha256: str
    task_file: str
    task_sha256: str
    robot: str

    @classmethod
    def of_task(cls, task: Task) -> Key:

        path = task.task_file
        digest = hashlib.sha256(path.read_bytes()).hexdigest() if path is not None and path.is_file() else ""
        return cls(
            task=task.name,
            scene_sha256=scene_facts(task).sha256,
            task_file="" if task.scene_dir is None else str(path or ""),
            task_sha256=digest,
            robot=task.robot.name,
        )


@dataclass(frozen=True)
class Entry:
    """One solved transfer: where to (`delta`: the task point, Δs then a shape task's σ), the
    final actions (T x m) that solve it, its N and d (in `unit`, from the C replay), how and when
    it was made, and the source it started from (`source_bag`: '' for the task's own
    demonstration; `source_sha256` hashes its actions)."""

    id: int
    key: Key
    delta: np.ndarray
    actions: np.ndarray
    iterations: int
    distance: float
    unit: str
    method: str
    seed: int
    created: str
    source_bag: str
    source_sha256: str

    def to_json(self, actions: bool = False) -> dict[str, Any]:
        """A JSON-friendly dict (the actions only when asked: T x m numbers)."""
        out: dict[str, Any] = {
            "id": self.id,
            "task": self.key.task,
            "delta": [float(v) for v in self.delta],
            "iterations": self.iterations,
            "distance": self.distance,
            "unit": self.unit,
            "method": self.method,
            "seed": self.seed,
            "created": self.created,
            "steps": int(self.actions.shape[0]),
            "actuators": int(self.actions.shape[1]),
            "scene_sha256": self.key.scene_sha256,
            "task_file": self.key.task_file,
            "robot": self.key.robot,
            "source_bag": self.source_bag,
        }
        if actions:
            out["actions"] = self.actions.tolist()
        return out


@dataclass(frozen=True)
class LibraryInfo:
    """What ``library info`` shows: the file, its size and schema, and entries per task."""

    path: Path
    size_bytes: int
    schema_version: int
    entries: dict[str, int]

    def to_json(self) -> dict[str, Any]:
        return {
            "path": str(self.path),
            "size_bytes": self.size_bytes,
            "schema_version": self.schema_version,
            "entries": dict(self.entries),
            "total": sum(self.entries.values()),
        }


def source_sha256(actions: np.ndarray) -> str:
    """A hash of a source's actions (its identity beside its bag's path)."""
    return hashlib.sha256(np.ascontiguousarray(actions, dtype="<f8").tobytes()).hexdigest()


def scaled_distance(deltas: np.ndarray, target: np.ndarray, scale: Sequence[float]) -> np.ndarray:
    """‖(Δs - target) / scale‖ per row: the path search's task-space metric (q_network.scaled_norm)."""
    return np.linalg.norm((np.asarray(deltas, float) - np.asarray(target, float)) / np.asarray(scale, float), axis=-1)
