"""A library of solved transfers: every successful run's task point (Δs, and a shape task's σ) and
final actions, so a later request to a nearby target can start from the nearest one instead of the
task's source demonstration.

One embedded SQLite file (Python's sqlite3, no server), shared by the CLI, ``transfer-many``
and the planner node. It runs in WAL mode with a busy timeout, every write is its own
``BEGIN IMMEDIATE`` transaction, so processes that write at once wait for each other instead
of failing or losing rows. An entry is found again only for the same task, the same scene
(sha256 of its files), the same task file (path and content) and the same robot, with actions
of the task's shape: a changed scene or task never starts from a stale answer.

Where it lives: :func:`default_path` (``$DIFFTRANSFER_LIBRARY``, else
``$XDG_DATA_HOME/ros_difftransfer/library.sqlite3``). No ROS, no JAX, no torch.
"""

from __future__ import annotations

import os
import sqlite3
import time
from collections.abc import Iterator, Sequence
from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import Any

import numpy as np

from ros_difftransfer.tasks import DELTA_NAMES
from ros_difftransfer.transfer.library_entries import (
    ENV_VAR,
    TIME_FORMAT,
    Entry,
    Key,
    LibraryError,
    LibraryInfo,
    default_path,
    library_for,
    scaled_distance,
    source_sha256,
    utc_now,
)
from ros_difftransfer.transfer.library_sql import (
    APPLICATION_ID,
    DATA_COLUMNS,
    ENTRY_COLUMNS,
    MIGRATIONS,
    SCHEMA,
    SCHEMA_VERSION,
    Transaction,
    entry_of_row,
    key_filter,
    point_of,
    shape_blob,
)

__all__ = [
    "ENV_VAR",
    "Entry",
    "Key",
    "Library",
    "LibraryError",
    "LibraryInfo",
    "default_path",
    "library_for",
    "open_library",
    "scaled_distance",
    "source_sha256",
    "utc_now",
]

#: Seconds a writer waits for another process's write to finish before it gives up.
BUSY_TIMEOUT_S = 60.0


class Library:
    """An open library file (see the module docstring); use as a context manager or `close()`.

    One connection per object: open one per thread (run_transfer opens its own per run)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path).expanduser()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise LibraryError(
                f"library {self.path}: cannot create its directory ({exc.strerror or exc}); "
                f"give another --library or set {ENV_VAR}"
            ) from None
        if self.path.is_dir():
            raise LibraryError(
                f"library {self.path} is a directory: give a file path, e.g. {self.path / 'library.sqlite3'}"
            )
        try:
            self._db = sqlite3.connect(str(self.path), timeout=BUSY_TIMEOUT_S, isolation_level=None)
        except sqlite3.Error as exc:
            raise LibraryError(f"library {self.path}: cannot open it ({exc}); give another --library") from None
        try:
            self._prepare()
        except sqlite3.DatabaseError as exc:
            self._db.close()
            raise LibraryError(
                f"library {self.path} is not a usable library ({exc}): move it away or give another --library"
            ) from None
        except LibraryError:
            self._db.close()
            raise

    def __enter__(self) -> Library:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._db.close()

    # ------------------------------------------------------------------ schema

    def _prepare(self) -> None:
        """WAL mode and the schema: created in a new file, checked in an existing one and brought
        up to this version when older."""
        self._retry(lambda: self._db.execute("PRAGMA journal_mode=WAL").fetchone())
        self._db.execute(f"PRAGMA busy_timeout={int(BUSY_TIMEOUT_S * 1000)}")
        app, version, tables = self._identity()
        if app == 0 and version == 0 and tables == 0:
            with self._write():  # another process may be making it too: the first one to write does
                app, version, tables = self._identity()
                if app == 0 and version == 0 and tables == 0:
                    for statement in filter(str.strip, SCHEMA.split(";")):
                        self._db.execute(statement)
                    self._db.execute(f"PRAGMA application_id={APPLICATION_ID}")
                    self._db.execute(f"PRAGMA user_version={SCHEMA_VERSION}")
                    return
        if app != APPLICATION_ID:
            raise LibraryError(
                f"library {self.path} is an SQLite database of another program, not a transfer "
                "library: give another --library"
            )
        if version > SCHEMA_VERSION:
            raise LibraryError(
                f"library {self.path} has schema version {version}, newer than this ros_difftransfer's "
                f"{SCHEMA_VERSION}: upgrade ros_difftransfer or give another --library"
            )
        if version < SCHEMA_VERSION:
            self._migrate()

    def _migrate(self) -> None:
        """Bring an older file to SCHEMA_VERSION, one version a transaction (another process may be
        migrating it too: the version is read again under the write lock)."""
        while True:
            with self._write():
                version = self._identity()[1]
                if version >= SCHEMA_VERSION:
                    return
                self._db.execute(MIGRATIONS[version + 1])
                self._db.execute(f"PRAGMA user_version={version + 1}")

    def _identity(self) -> tuple[int, int, int]:
        """The file's application id, schema version and number of schema objects (all 0: new)."""
        app = int(self._db.execute("PRAGMA application_id").fetchone()[0])
        version = int(self._db.execute("PRAGMA user_version").fetchone()[0])
        return app, version, int(self._db.execute("SELECT count(*) FROM sqlite_master").fetchone()[0])

    def _retry(self, call: Any) -> Any:
        """`call()`, again while another connection holds a lock SQLite does not wait on (changing
        the journal mode), for at most BUSY_TIMEOUT_S."""
        deadline = time.monotonic() + BUSY_TIMEOUT_S
        while True:
            try:
                return call()
            except sqlite3.OperationalError as exc:
                if "locked" not in str(exc) or time.monotonic() > deadline:
                    raise
                time.sleep(0.01)

    def _write(self) -> Transaction:
        return Transaction(self._db, self._retry)

    @property
    def schema_version(self) -> int:
        return int(self._db.execute("PRAGMA user_version").fetchone()[0])

    # ------------------------------------------------------------------ writing

    def add(
        self,
        key: Key,
        delta: Any,
        actions: Any,
        *,
        iterations: int,
        distance: float,
        unit: str,
        method: str,
        seed: int = 0,
        source_bag: str | Path | None = None,
        source_actions: Any = None,
        created: str | None = None,
    ) -> int:
        """Store one solved transfer at the task point `delta` (Δs, then a shape task's σ); its id.
        `created` (UTC ISO, default now) is for imports and tests."""
        d = np.asarray(delta, float).reshape(-1)
        a = np.ascontiguousarray(actions, dtype="<f8")
        if d.size < 6 or not np.all(np.isfinite(d)):
            raise ValueError(f"an entry's task point must be 6 finite numbers (Δs), then its shape's, got {d.tolist()}")
        if a.ndim != 2 or a.size == 0 or not np.all(np.isfinite(a)):
            raise ValueError(f"an entry's actions must be a finite T x m array, got shape {a.shape}")
        row = (
            key.task,
            key.scene_sha256,
            key.task_file,
            key.task_sha256,
            key.robot,
            *map(float, d[:6]),
            int(a.shape[0]),
            int(a.shape[1]),
            sqlite3.Binary(a.tobytes()),
            int(iterations),
            float(distance),
            str(unit),
            str(method),
            int(seed),
            created or utc_now(),
            str(Path(source_bag).resolve()) if source_bag else "",
            source_sha256(source_actions) if source_actions is not None else "",
            sqlite3.Binary(shape_blob(d)),
        )
        with self._write():
            cur = self._db.execute(
                f"INSERT INTO transfers ({', '.join(DATA_COLUMNS)}) VALUES ({', '.join('?' * len(DATA_COLUMNS))})", row
            )
        return int(cur.lastrowid)

    def prune(
        self,
        *,
        task: str | None = None,
        older_than_days: float | None = None,
        keep: int | None = None,
        vacuum: bool = True,
    ) -> int:
        """Delete the entries that match every criterion given: of `task`, made more than
        `older_than_days` ago, and not among the `keep` newest of their task. At least one
        criterion; the number deleted. `vacuum` then gives the freed pages back to the disk."""
        if task is None and older_than_days is None and keep is None:
            raise ValueError(
                "prune needs a criterion (a task, an age or a number to keep); to empty the library, delete its file"
            )
        if older_than_days is not None and older_than_days < 0:
            raise ValueError(f"the age to prune must be >= 0 days, got {older_than_days}")
        if keep is not None and keep < 0:
            raise ValueError(f"the number of entries to keep must be >= 0, got {keep}")
        where, args = ["1"], []
        if task is not None:
            where.append("task = ?")
            args.append(task)
        if older_than_days is not None:
            cutoff = datetime.now(timezone.utc) - timedelta(days=older_than_days)
            where.append("created < ?")
            args.append(cutoff.strftime(TIME_FORMAT))
        if keep is not None:
            where.append(
                "id NOT IN (SELECT id FROM (SELECT id, ROW_NUMBER() OVER (PARTITION BY task ORDER BY "
                "created DESC, id DESC) AS newest FROM transfers) WHERE newest <= ?)"
            )
            args.append(int(keep))
        with self._write():
            deleted = self._db.execute(f"DELETE FROM transfers WHERE {' AND '.join(where)}", args).rowcount
        if vacuum and deleted:
            self._retry(lambda: self._db.execute("VACUUM"))
        return int(deleted)

    # ------------------------------------------------------------------ reading

    def nearest(
        self, key: Key, target: Any, scale: Sequence[float], shape: tuple[int, int] | None = None
    ) -> tuple[Entry, float] | None:
        """The entry of `key` (and actions of `shape`, when given) nearest to `target` in the scaled
        norm ‖(Δs - target) / scale‖, and that distance; None when the key has no entry. Ties go to
        the newest."""
        found = self.nearest_k(key, target, scale, 1, shape)
        return found[0] if found else None

    def nearest_k(
        self, key: Key, target: Any, scale: Sequence[float], k: int, shape: tuple[int, int] | None = None
    ) -> list[tuple[Entry, float]]:
        """The `k` entries of `key` (and `shape`) nearest to `target` (a task point) in the scaled
        norm, nearest first (ties: the newest first), each with its distance; entries of another
        number of shape values are not of this task."""
        where, args = key_filter(key, shape)
        rows = self._db.execute(
            f"SELECT id, {', '.join(DELTA_NAMES)}, shape FROM transfers WHERE {where} ORDER BY id DESC", args
        ).fetchall()
        target = np.asarray(target, float).reshape(-1)
        points = [(int(r[0]), point_of(r[1:7], r[7])) for r in rows]
        points = [(i, p) for i, p in points if p.size == target.size]
        if not points:
            return []
        dist = scaled_distance(np.stack([p for _, p in points]), target, scale)
        out = []
        for i in np.argsort(dist, kind="stable")[: max(1, int(k))]:
            entry = self.get(points[i][0])
            assert entry is not None
            out.append((entry, float(dist[i])))
        return out

    def get(self, entry_id: int) -> Entry | None:
        """The entry `entry_id`, None when there is none."""
        row = self._db.execute(f"SELECT {ENTRY_COLUMNS} FROM transfers WHERE id = ?", (int(entry_id),)).fetchone()
        return None if row is None else entry_of_row(row)

    def entries(self, task: str | None = None, key: Key | None = None) -> Iterator[Entry]:
        """Every entry (of `task`, or of `key`), oldest first."""
        where, args = key_filter(key, None) if key is not None else ("1", [])
        if task is not None:
            where += " AND task = ?"
            args = [*args, task]
        for row in self._db.execute(f"SELECT {ENTRY_COLUMNS} FROM transfers WHERE {where} ORDER BY id", args):
            yield entry_of_row(row)

    def count(self, task: str | None = None) -> int:
        if task is None:
            return int(self._db.execute("SELECT count(*) FROM transfers").fetchone()[0])
        return int(self._db.execute("SELECT count(*) FROM transfers WHERE task = ?", (task,)).fetchone()[0])

    def info(self) -> LibraryInfo:
        """The file, its size on disk (its WAL included), its schema and the entries per task."""
        counts = dict(self._db.execute("SELECT task, count(*) FROM transfers GROUP BY task ORDER BY task").fetchall())
        size = sum(p.stat().st_size for p in (self.path, Path(f"{self.path}-wal")) if p.exists())
        return LibraryInfo(self.path, size, self.schema_version, {str(k): int(v) for k, v in counts.items()})


def open_library(path: str | Path | None = None) -> Library:
    """The library at `path` (default: :func:`default_path`), created with its schema when new;
    LibraryError when the default is turned off or the file cannot be a library."""
    if path is None:
        path = default_path()
        if path is None:
            raise LibraryError(
                f"the default library is turned off ({ENV_VAR}={os.environ.get(ENV_VAR)}): "
                "give a library file with --library PATH"
            )
    return Library(path)
