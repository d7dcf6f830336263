"""The library's SQLite file: its schema, a row as an entry, the filter a key makes, a write transaction."""

from __future__ import annotations

import sqlite3
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ros_difftransfer.tasks import DELTA_NAMES
from ros_difftransfer.transfer.library_entries import Entry, Key

#: The schema this module writes (the file's ``PRAGMA user_version``); a newer file is refused,
#: an older one brought up to it (:data:`MIGRATIONS`). 2: an entry's shape σ (a shape task's).
SCHEMA_VERSION = 2


#: The file's ``PRAGMA application_id`` ("DTLB"): tells a library from another program's database.
APPLICATION_ID = 0x44544C42


SCHEMA = f"""
CREATE TABLE transfers (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    task TEXT NOT NULL,
    scene_sha256 TEXT NOT NULL,
    task_file TEXT NOT NULL,
    task_sha256 TEXT NOT NULL,
    robot TEXT NOT NULL,
    {", ".join(f"{c} REAL NOT NULL" for c in DELTA_NAMES)},
    steps INTEGER NOT NULL,
    actuators INTEGER NOT NULL,
    actions BLOB NOT NULL,
    iterations INTEGER NOT NULL,
    distance REAL NOT NULL,
    unit TEXT NOT NULL,
    method TEXT NOT NULL,
    seed INTEGER NOT NULL,
    created TEXT NOT NULL,
    source_bag TEXT NOT NULL,
    source_sha256 TEXT NOT NULL,
    shape BLOB NOT NULL DEFAULT x''
);
CREATE INDEX transfers_key ON transfers (task, scene_sha256, task_file, task_sha256, robot);
CREATE INDEX transfers_created ON transfers (task, created);
"""

#: What brings a file of schema version v - 1 to v: its entries are of tasks without a shape.
MIGRATIONS: dict[int, str] = {2: "ALTER TABLE transfers ADD COLUMN shape BLOB NOT NULL DEFAULT x''"}


class Transaction:
    """``BEGIN IMMEDIATE`` ... ``COMMIT`` (``ROLLBACK`` on an error): a write that takes the file's
    write lock first, waiting up to the busy timeout for another process's write."""

    def __init__(self, db: sqlite3.Connection, retry: Callable[[Callable[[], Any]], Any]) -> None:
        self.db, self.retry = db, retry

    def __enter__(self) -> None:
        self.retry(lambda: self.db.execute("BEGIN IMMEDIATE"))

    def __exit__(self, exc_type: object, *exc: object) -> None:
        self.db.execute("ROLLBACK" if exc_type is not None else "COMMIT")


#: The columns an entry is written with (the id is the database's), in the order of a row.
DATA_COLUMNS = (
    "task",
    "scene_sha256",
    "task_file",
    "task_sha256",
    "robot",
    *DELTA_NAMES,
    "steps",
    "actuators",
    "actions",
    "iterations",
    "distance",
    "unit",
    "method",
    "seed",
    "created",
    "source_bag",
    "source_sha256",
    "shape",
)
#: Every column of a row, as a SELECT names them.
ENTRY_COLUMNS = ", ".join(("id", *DATA_COLUMNS))


def point_of(delta: Sequence[float], shape: bytes) -> np.ndarray:
    """An entry's task point: its Δs columns, then its shape σ (none for a task without one)."""
    return np.concatenate([np.asarray(delta, float), np.frombuffer(shape, dtype="<f8")])


def shape_blob(point: np.ndarray) -> bytes:
    """The shape column of a task point (6 + k numbers): σ as little-endian doubles."""
    return np.ascontiguousarray(point[6:], dtype="<f8").tobytes()


def entry_of_row(row: Sequence[Any]) -> Entry:
    steps, actuators = int(row[12]), int(row[13])
    actions = np.frombuffer(row[14], dtype="<f8").reshape(steps, actuators).astype(float)
    return Entry(
        id=int(row[0]),
        key=Key(*row[1:6]),
        delta=point_of(row[6:12], row[23]),
        actions=actions,
        iterations=int(row[15]),
        distance=float(row[16]),
        unit=str(row[17]),
        method=str(row[18]),
        seed=int(row[19]),
        created=str(row[20]),
        source_bag=str(row[21]),
        source_sha256=str(row[22]),
    )


def key_filter(key: Key | None, shape: tuple[int, int] | None) -> tuple[str, list[Any]]:
    assert key is not None
    where = "task = ? AND scene_sha256 = ? AND task_file = ? AND task_sha256 = ? AND robot = ?"
    args: list[Any] = [key.task, key.scene_sha256, key.task_file, key.task_sha256, key.robot]
    if shape is not None:
        where += " AND steps = ? AND actuators = ?"
        args += [int(shape[0]), int(shape[1])]
    return where, args
