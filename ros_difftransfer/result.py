"""The outcome of one transfer run: one type from the search to the bag, the ROS messages and the JSON.

A method (``path_search``, ``linear_interpolation``, ``run.direct``) returns a :class:`RunResult`
unjudged: ``success`` says whether its hops reached Δs_target in the optimiser's simulator, and
the distances are NaN. :func:`ros_difftransfer.run.run_transfer` then judges it by a C-engine
replay (success and d from there, d_mjx from the optimiser's own rollout). Its bag's summary is
:meth:`RunResult.summary`, which the planner also sends in its answer, and the CLI's JSON is
:func:`run_json` of that summary, in this process and in a client of the nodes alike.
No ROS, no JAX.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from ros_difftransfer.bags.records import HopRecord, SummaryRecord

if TYPE_CHECKING:
    from ros_difftransfer.verify import Replay


@dataclass(eq=False)
class HopLog(HopRecord):
    """One transfer-step attempt as a bag records it (where to, its cost and outcome, Q's
    estimate when chosen), plus the depth of the sub-task it extended on the search stack."""

    depth: int = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        self.depth = int(self.depth)


@dataclass
class RunResult:
    """One run's record: what the method did, and (once judged) d from the C-engine replay.

    `actions` and `path` belong to the target on success; on failure, to the deepest accepted
    sub-task (the source when none was accepted), so the two always describe the same node and
    `final_delta` is the Δs the final actions solve. `iterations` is N over all attempts,
    rejected ones included; `subtasks` counts accepted hops (those of popped dead ends included),
    `len(path) - 1` is the final path's number of hops.
    """

    method: str
    seed: int
    delta_target: np.ndarray
    success: bool
    actions: np.ndarray
    path: list[np.ndarray]
    hops: list[HopLog]
    iterations: int  # N: gradient iterations over all hops
    rejected: int
    rollouts: int
    subtasks: int
    reason: str
    wall_s: float
    config: dict[str, Any]
    backtracks: int = 0
    final_hop: int | None = None
    task: str = ""
    distance: float = math.nan  # C-engine replay, task unit (set when judged)
    distance_mjx: float = math.nan  # the optimiser's own replay (MJX)
    distance_unit: str = ""
    bag: Path | None = None
    replay: Replay | None = field(default=None, repr=False)

    @classmethod
    def of_hops(cls, *, method: str, seed: int, delta_target: np.ndarray, success: bool, reason: str,
                actions: np.ndarray, path: Sequence[np.ndarray], hops: Sequence[HopLog], rollouts: int,
                wall_s: float, config: dict[str, Any], backtracks: int = 0,
                final_hop: int | None = None) -> RunResult:
        """An unjudged result whose N, sub-task and rejection counts are those of its `hops`."""
        hops = list(hops)
        return cls(method=method, seed=seed, delta_target=np.asarray(delta_target, float), success=success,
                   actions=np.asarray(actions), path=list(path), hops=hops,
                   iterations=sum(h.iterations for h in hops), rejected=sum(not h.accepted for h in hops),
                   rollouts=int(rollouts), subtasks=sum(h.accepted for h in hops), reason=reason, wall_s=wall_s,
                   config=config, backtracks=backtracks, final_hop=final_hop)

    @property
    def final_delta(self) -> np.ndarray:
        """The Δs that the final actions solve (the last node of `path`)."""
        return self.path[-1]

    def summary(self) -> SummaryRecord:
        """The run's summary record: what its bag and the planner's answer hold."""
        return SummaryRecord(
            task=self.task, method=self.method, seed=self.seed, delta_target=self.delta_target, success=self.success,
            iterations=self.iterations, subtasks=self.subtasks, rejected=self.rejected, rollouts=self.rollouts,
            distance=self.distance, distance_mjx=self.distance_mjx, distance_unit=self.distance_unit,
            wall_s=self.wall_s, reason=self.reason, params_yaml=yaml.safe_dump(self.config, sort_keys=True))

    def to_json(self) -> dict[str, Any]:
        """The CLI's JSON object (see :func:`run_json`)."""
        return run_json(self.summary(), self.hops, self.bag)


def run_json(summary: SummaryRecord, hops: Sequence[HopRecord], bag: str | Path | None) -> dict[str, Any]:
    """The CLI's JSON object of a run: its summary, every attempt and where its bag is.

    The one place it is made: from a RunResult in this process, and from the planner's answer
    (or a result bag) in a client of the nodes, which so rebuild nothing."""
    return {
        "task": summary.task,
        "method": summary.method,
        "seed": summary.seed,
        "delta_target": [float(v) for v in summary.delta_target],
        "success": summary.success,
        "iterations": summary.iterations,
        "subtasks": summary.subtasks,
        "rejected": summary.rejected,
        "rollouts": summary.rollouts,
        "distance": summary.distance,
        "distance_mjx": summary.distance_mjx,
        "distance_unit": summary.distance_unit,
        "wall_s": round(summary.wall_s, 3),
        "reason": summary.reason,
        "bag": str(bag) if bag else None,
        "path": [
            {"hop": h.hop_index, "delta": [float(v) for v in h.delta], "iterations": h.iterations,
             "loss": h.loss, "distance": h.distance, "accepted": h.accepted}
            for h in hops
        ],
        "params": yaml.safe_load(summary.params_yaml) or {},
    }
