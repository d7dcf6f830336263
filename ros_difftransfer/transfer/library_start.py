"""A run's use of the library of solved transfers: where it starts, whether a stored answer already
solves it, and its own entry once it succeeds."""

from __future__ import annotations

import logging
import math
import sqlite3
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ros_difftransfer.bags import ActionRecord
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.search.result import HopLog, RunResult
from ros_difftransfer.search.solver import SolverPort
from ros_difftransfer.tasks import Task
from ros_difftransfer.transfer.checkpoint import Checkpoint
from ros_difftransfer.transfer.library import Key, Library, LibraryError, scaled_distance
from ros_difftransfer.transfer.verdict import judged

_log = logging.getLogger(__name__)


class LibraryRun:
    """A run's use of the library: its start (the nearest entry, when nearer than the source) and,
    on success, its entry. A library that cannot be opened, read or written is reported in one
    warning line and the run goes on without it (from the source); `record` says what happened."""

    def __init__(self, path: str | Path | None, task: Task) -> None:
        self.store: Library | None = None
        self.record: dict[str, Any] = {}
        self.start_q = math.nan  # the screened start's final object joint at the target
        if path is None:
            return
        self.record = {"path": str(Path(path).expanduser()), "start": "source", "added": None, "error": ""}
        try:
            self.key = Key.of_task(task)
            self.store = Library(path)
        except (LibraryError, OSError) as exc:
            self._fail(exc)

    def _fail(self, exc: Exception) -> None:
        text = (
            str(exc) if isinstance(exc, LibraryError) else f"library {self.record['path']}: {type(exc).__name__}: {exc}"
        )
        self.record["error"] = text
        _log.warning("difftransfer: %s; going on without the library", text)
        self.close()

    def start(
        self,
        source: ActionRecord,
        target: np.ndarray,
        cfg: PathSearchConfig,
        resume: Checkpoint | None,
        allowed: bool,
        port: SolverPort,
    ) -> Checkpoint:
        """Where the run starts: `resume` when given, else, when the method may start from an entry
        (`allowed`), the best of the `cfg.hop_population` entries nearest to `target` that are nearer
        than the source: the one whose actions leave the lowest L_task at the target, found in one
        batched rollout (the hop candidates' batch), else the source. The record says which, with
        the start's Δs, both scaled distances and how many entries were screened."""
        own = Checkpoint(source.delta, source.actuator_targets, [source.delta], [])
        if resume is not None:
            if self.record:
                self.record["start"] = "checkpoint"
            return resume
        if self.store is None:
            return own
        apart = float(scaled_distance(source.delta, target, cfg.scale))
        self.record.update(
            start_delta=[float(v) for v in source.delta], start_distance=apart, source_distance=apart, screened=0
        )
        try:
            found = (
                self.store.nearest_k(self.key, target, cfg.scale, cfg.hop_population, source.actuator_targets.shape)
                if allowed
                else []
            )
        except (sqlite3.Error, OSError) as exc:
            self._fail(exc)
            return own
        nearer = [(entry, distance) for entry, distance in found if distance < apart]
        if not nearer:
            return own
        best, before = 0, port.cost.copy()
        if len(nearer) > 1:
            stack = np.stack([entry.actions for entry, _ in nearer])
            pad = np.repeat(stack[:1], cfg.hop_population - len(nearer), axis=0)
            batch = np.concatenate([stack, pad])
            losses, q_final = port.rollout_batch(batch, np.repeat(target[None], len(batch), axis=0))
            best = int(np.argmin(np.where(np.isfinite(losses[: len(nearer)]), losses[: len(nearer)], np.inf)))
            self.record.update(screened=len(nearer), start_loss=float(losses[best]))
            self.start_q = float(q_final[best])
        entry, distance = nearer[best]
        self.record.update(start=entry.id, start_delta=[float(v) for v in entry.delta], start_distance=distance)
        return Checkpoint(entry.delta, entry.actions, [entry.delta], [], cost=port.cost.since(before))

    def answer(
        self,
        spec: Task,
        method: str,
        seed: int,
        target: np.ndarray,
        cfg: PathSearchConfig,
        start: Checkpoint,
        on_hop: Callable[[HopLog], None] | None,
    ) -> RunResult | None:
        """The screened start as the run's answer when its actions already leave L_task within
        ε_final at the target and the C replay agrees (the screening batch is its one simulator
        call in N); else None, and the run searches from it."""
        loss = self.record.get("start_loss", math.inf)
        if self.store is None or not loss <= cfg.eps_final:
            return None
        rep = replay(spec, start.actions, target)
        if not rep.success:
            return None
        hop = HopLog(
            hop_index=0,
            delta=target,
            iterations=1,
            loss=loss,
            distance=spec.distance(self.start_q),
            accepted=True,
            q_value=float("nan"),
            depth=1,
        )
        if on_hop:
            on_hop(hop)
        self.record["answered"] = True
        res = RunResult.of_hops(
            method=method,
            seed=seed,
            delta_target=target,
            success=True,
            reason="reached target: a library entry's actions",
            actions=start.actions,
            path=[*start.path, target],
            hops=[hop],
            rollouts=start.cost.rollouts,
            wall_s=0.0,
            config=cfg.to_dict(),
            final_hop=0,
        )
        return judged(res, spec, target, rep, hop.distance, start.cost)

    def add(self, result: RunResult, source: ActionRecord, source_bag: str | Path | None) -> None:
        """Store a successful run (judged by the C replay) as an entry, unless it is an entry's
        own answer at that entry's Δs (it would store the same actions twice)."""
        if self.store is None or not result.success:
            return
        if self.record.get("answered") and self.record.get("start_distance") == 0.0:
            return
        try:
            self.record["added"] = self.store.add(
                self.key,
                result.delta_target,
                result.actions,
                iterations=result.iterations,
                distance=result.distance,
                unit=result.distance_unit,
                method=result.method,
                seed=result.seed,
                source_bag=source_bag,
                source_actions=source.actuator_targets,
            )
        except (sqlite3.Error, OSError, ValueError) as exc:
            self._fail(exc)

    def close(self) -> None:
        if self.store is not None:
            self.store.close()
            self.store = None
