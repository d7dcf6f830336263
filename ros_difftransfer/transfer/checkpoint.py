"""What a run has reached, kept as it goes: its last accepted sub-task, the path to it, its attempts and cost.

A run given a checkpoint goes on from that sub-task, so a transfer cut short (a peer died)
loses no accepted hop; `Tracker` follows a run through its solver port and makes them.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ros_difftransfer.search.hops import StepRequest
from ros_difftransfer.search.result import Cost, HopLog
from ros_difftransfer.search.solver import SolverPort


@dataclass
class Checkpoint:
    """What a run has reached: its last accepted sub-task (Δs and the actions that solve it), the path
    of accepted sub-tasks from the source to it, every attempt so far, what they cost and the
    wall time the run had taken (`wall_s`, counted into the resumed run's).

    A run given one (`run_transfer(resume=...)`) goes on from that sub-task, so a transfer cut
    short (a peer died, a time-boxed protocol call ended) loses no accepted hop. Saved as one
    .npz (`save`, `load`)."""

    delta: np.ndarray
    actions: np.ndarray
    path: list[np.ndarray]
    hops: list[HopLog]
    cost: Cost = field(default_factory=Cost)
    wall_s: float = 0.0

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        hops = [
            {
                f.name: (getattr(h, f.name).tolist() if f.name == "delta" else getattr(h, f.name))
                for f in dataclasses.fields(h)
            }
            for h in self.hops
        ]
        meta = json.dumps({"hops": hops, "cost": dataclasses.asdict(self.cost), "wall_s": self.wall_s})
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, delta=self.delta, actions=self.actions, path=np.asarray(self.path, float), meta=np.array(meta))
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Checkpoint:
        with np.load(Path(path)) as data:
            meta = json.loads(str(data["meta"]))
            return cls(
                delta=np.array(data["delta"]),
                actions=np.array(data["actions"]),
                path=[np.array(p) for p in data["path"]],
                hops=[HopLog(**h) for h in meta["hops"]],
                cost=Cost(**meta["cost"]),
                wall_s=float(meta.get("wall_s", 0.0)),
            )


class Tracker:
    """Follows a run through its port and `on_hop`: the path to each sub-task a transfer step reached,
    and after each accepted attempt a Checkpoint of the deepest point reached so far."""

    def __init__(
        self,
        port: SolverPort,
        start: Checkpoint,
        on_hop: Callable[[HopLog], None] | None,
        checkpoint: Callable[[Checkpoint], None] | None,
    ) -> None:
        self.port, self.on_hop, self.checkpoint = port, on_hop, checkpoint
        self.paths = {tuple(start.delta): list(start.path)}
        self.last = start
        self.hops = list(start.hops)
        self.cost0 = start.cost
        self.cost_start = port.cost.copy()
        self.clock = time.perf_counter() - start.wall_s

    def __getattr__(self, name: str) -> Any:
        return getattr(self.port, name)

    def transfer_step(self, step: StepRequest) -> Any:
        out = self.port.transfer_step(step)
        if out.success:
            start, reached = np.asarray(step.delta_start, float), np.asarray(step.delta_next, float)
            path = [*self.paths.get(tuple(start), [start]), reached]
            self.paths.setdefault(tuple(reached), path)
            self.last = Checkpoint(reached, np.asarray(out.actions, float), path, [])
        return out

    def hop(self, hop: HopLog) -> None:
        hop = dataclasses.replace(hop, hop_index=len(self.hops))
        self.hops.append(hop)
        if self.on_hop is not None:
            self.on_hop(hop)
        if hop.accepted and self.checkpoint is not None:
            self.checkpoint(
                dataclasses.replace(
                    self.last,
                    hops=list(self.hops),
                    cost=self.cost0.plus(self.port.cost.since(self.cost_start)),
                    wall_s=time.perf_counter() - self.clock,
                )
            )
