"""The outcome of one transfer run: one type from the search to the bag, the ROS messages and the JSON.

A method (``path_search``, ``linear_interpolation``, ``run.direct``) returns a :class:`RunResult`
unjudged: ``success`` says whether its hops reached Δs_target in the optimiser's simulator, and
the distances are NaN. :func:`ros_difftransfer.transfer.run.run_transfer` then judges it by a C-engine
replay (success and d from there, d_mjx from the optimiser's own rollout). Its bag's summary is
:meth:`RunResult.summary`, which the planner also sends in its answer, and the CLI's JSON is
:func:`run_json` of that summary, in this process and in a client of the nodes alike.
No ROS, no JAX.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from ros_difftransfer.bags.records import HopRecord, SummaryRecord

if TYPE_CHECKING:
    from ros_difftransfer.engine.replay import Replay


@dataclass
class Cost:
    """What a run simulated, in units every method shares.

    ``forward_steps`` and ``backward_steps`` count control steps simulated forward and
    differentiated backward; ``rollouts`` counts forward simulations of T steps (those inside a
    gradient evaluation included), ``gradient_evals`` those that were also differentiated;
    ``batched_calls`` counts calls into the simulator (a batch of B counts once), ``sim_s`` the
    seconds spent inside them."""

    forward_steps: int = 0
    backward_steps: int = 0
    rollouts: int = 0
    gradient_evals: int = 0
    batched_calls: int = 0
    sim_s: float = 0.0

    def add_rollouts(self, count: int, steps: int, seconds: float = 0.0) -> None:
        """Account for one call that simulated `count` rollouts of `steps` control steps forward."""
        self.forward_steps += count * steps
        self.rollouts += count
        self.batched_calls += 1
        self.sim_s += seconds

    def add_gradients(self, count: int, steps: int, seconds: float = 0.0) -> None:
        """Account for one call that evaluated `count` value_and_grads of `steps` control steps."""
        self.forward_steps += count * steps
        self.backward_steps += count * steps
        self.rollouts += count
        self.gradient_evals += count
        self.batched_calls += 1
        self.sim_s += seconds

    def add_step(self, step: Any, steps: int, seconds: float = 0.0) -> None:
        """Account for one transfer step (a transfer_step.TransferResult or the transfer node's
        answer): its `rollouts` (its gradients' forward passes among them), `gradient_evals`
        and `batched_calls`, each of `steps` control steps."""
        self.forward_steps += int(step.rollouts) * steps
        self.backward_steps += int(step.gradient_evals) * steps
        self.rollouts += int(step.rollouts)
        self.gradient_evals += int(step.gradient_evals)
        self.batched_calls += int(step.batched_calls)
        self.sim_s += seconds

    def plus(self, other: Cost) -> Cost:
        """The sum of two accounts (a resumed run's and the checkpoint's it went on from)."""
        return Cost(**{f.name: getattr(self, f.name) + getattr(other, f.name) for f in dataclasses.fields(self)})

    def add_steps(self, steps: Sequence[Any], control_steps: int, calls: int, seconds: float = 0.0) -> None:
        """Account for transfer steps run as one batch: each one's rollouts and gradients, and the
        `calls` into the simulator that they shared (each counted once)."""
        for step in steps:
            self.add_step(step, control_steps)
            self.batched_calls -= int(step.batched_calls)
        self.batched_calls += int(calls)
        self.sim_s += seconds

    def since(self, start: Cost) -> Cost:
        """The cost accumulated after the snapshot `start` (a copy taken earlier)."""
        return Cost(**{f.name: getattr(self, f.name) - getattr(start, f.name) for f in dataclasses.fields(self)})

    def copy(self) -> Cost:
        return dataclasses.replace(self)

    def to_dict(self) -> dict[str, float]:
        return {**dataclasses.asdict(self), "sim_s": round(self.sim_s, 3)}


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
    cost: Cost = field(default_factory=Cost)
    iterations_offline: int = 0  # N spent before the run and shared by many (MAML's meta-training)
    resumed: int = 0  # attempts carried over from a checkpoint (a run that went on after its peer died)
    benchmark: str = ""  # the benchmark's element that also judged the final actions ("": no such judge)
    benchmark_success: bool = False  # that judge's verdict (judge.judge: the unmodified model, its own rule)
    benchmark_distance: float = math.nan
    #: The largest ratio of the final actions to each of the robot's limits (`engine.controller.
    #: limit_report`: the commanded motion's position, velocity, acceleration and jerk, the C
    #: replay's arm velocity and acceleration), set when judged.
    limits: dict[str, float] = field(default_factory=dict)
    # How the run used a library of solved transfers ({} without one): its path, the start
    # ("source", "checkpoint" or an entry id) with the start's Δs and scaled distance to the
    # target, the source's distance, the entry it was added as (None: not added) and an error
    # that stopped the library's use ("" none). Kept in the summary's params_yaml as `library`.
    library: dict[str, Any] = field(default_factory=dict)
    #: A shape task's target shape σ by parameter name (empty: a pose-only task); the summary's
    #: params record it under `shape`, beside `delta_target`'s last k numbers.
    shape: dict[str, float] = field(default_factory=dict)

    @classmethod
    def of_hops(
        cls,
        *,
        method: str,
        seed: int,
        delta_target: np.ndarray,
        success: bool,
        reason: str,
        actions: np.ndarray,
        path: Sequence[np.ndarray],
        hops: Sequence[HopLog],
        rollouts: int,
        wall_s: float,
        config: dict[str, Any],
        backtracks: int = 0,
        final_hop: int | None = None,
    ) -> RunResult:
        """An unjudged result whose N, sub-task and rejection counts are those of its `hops`."""
        hops = list(hops)
        return cls(
            method=method,
            seed=seed,
            delta_target=np.asarray(delta_target, float),
            success=success,
            actions=np.asarray(actions),
            path=list(path),
            hops=hops,
            iterations=sum(h.iterations for h in hops),
            rejected=sum(not h.accepted for h in hops),
            rollouts=int(rollouts),
            subtasks=sum(h.accepted for h in hops),
            reason=reason,
            wall_s=wall_s,
            config=config,
            backtracks=backtracks,
            final_hop=final_hop,
        )

    @property
    def final_delta(self) -> np.ndarray:
        """The Δs that the final actions solve (the last node of `path`)."""
        return self.path[-1]

    def summary(self) -> SummaryRecord:
        """The run's summary record: what its bag and the planner's answer hold."""
        return SummaryRecord(
            task=self.task,
            method=self.method,
            seed=self.seed,
            delta_target=self.delta_target,
            success=self.success,
            iterations=self.iterations,
            subtasks=self.subtasks,
            rejected=self.rejected,
            rollouts=self.rollouts,
            distance=self.distance,
            distance_mjx=self.distance_mjx,
            distance_unit=self.distance_unit,
            wall_s=self.wall_s,
            reason=self.reason,
            params_yaml=yaml.safe_dump(
                {
                    **self.config,
                    **({"library": self.library} if self.library else {}),
                    **({"shape": self.shape} if self.shape else {}),
                },
                sort_keys=True,
            ),
            forward_steps=self.cost.forward_steps,
            backward_steps=self.cost.backward_steps,
            gradient_evals=self.cost.gradient_evals,
            batched_calls=self.cost.batched_calls,
            sim_s=self.cost.sim_s,
            iterations_offline=self.iterations_offline,
            resumed=self.resumed,
            benchmark=self.benchmark,
            benchmark_success=self.benchmark_success,
            benchmark_distance=self.benchmark_distance,
            limit_names=list(self.limits),
            limit_ratios=np.array(list(self.limits.values()), float),
        )

    def line(self) -> str:
        """The run in one line (the planner's answer and log): why it ended, d by the C replay and by
        MJX, N, sub-tasks, rejected attempts, wall time, what it resumed and its bag."""
        return (
            f"{self.reason}; d = {self.distance:.3g} {self.distance_unit} (MJX {self.distance_mjx:.3g}), "
            f"{self.iterations} iterations, {self.subtasks} sub-tasks, {self.rejected} rejected, {self.wall_s:.1f} s"
            + (f", resumed after {self.resumed} attempts" if self.resumed else "")
            + (", {:.2g}x the {} limit".format(*max((v, k) for k, v in self.limits.items())) if self.limits else "")
            + (f", bag {self.bag}" if self.bag else "")
        )

    def to_json(self) -> dict[str, Any]:
        """The CLI's JSON object (see :func:`run_json`)."""
        return run_json(self.summary(), self.hops, self.bag)


def run_json(summary: SummaryRecord, hops: Sequence[HopRecord], bag: str | Path | None) -> dict[str, Any]:
    """The CLI's JSON object of a run: its summary, every attempt and where its bag is.

    The one place it is made: from a RunResult in this process, and from the planner's answer
    (or a result bag) in a client of the nodes, which so rebuild nothing. `start` says where the
    run started ({"from": "source"}, or "library" with the entry's id, Δs and scaled distance to
    the target) and `library` how it used one (None: it had none); both come from the params'
    `library` key, which `params` leaves out."""
    params = yaml.safe_load(summary.params_yaml) or {}
    library = params.pop("library", None)
    shape = params.pop("shape", None)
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
        "iterations_offline": summary.iterations_offline,
        "resumed": summary.resumed,
        "benchmark": summary.benchmark or None,
        "benchmark_success": summary.benchmark_success if summary.benchmark else None,
        "benchmark_distance": summary.benchmark_distance if summary.benchmark else None,
        "limits": dict(zip(summary.limit_names, summary.limit_ratios.tolist(), strict=True)) or None,
        "cost": {
            "forward_steps": summary.forward_steps,
            "backward_steps": summary.backward_steps,
            "rollouts": summary.rollouts,
            "gradient_evals": summary.gradient_evals,
            "batched_calls": summary.batched_calls,
            "sim_s": round(summary.sim_s, 3),
        },
        "bag": str(bag) if bag else None,
        **({"shape": shape} if shape else {}),
        "path": [
            {
                "hop": h.hop_index,
                "delta": [float(v) for v in h.delta],
                "iterations": h.iterations,
                "loss": h.loss,
                "distance": h.distance,
                "accepted": h.accepted,
            }
            for h in hops
        ],
        "start": start_json(library),
        "library": None
        if library is None
        else {"path": library.get("path"), "added": library.get("added"), "error": library.get("error") or None},
        "params": params,
    }


def start_json(library: dict[str, Any] | None) -> dict[str, Any]:
    """Where a run started, from its `library` record (None: it had no library, so the source)."""
    if not library:
        return {"from": "source"}
    start = library.get("start", "source")
    out: dict[str, Any] = {"from": "library" if isinstance(start, int) else str(start)}
    if isinstance(start, int):
        out["entry"] = start
    if "start_delta" in library:
        out["delta"] = [float(v) for v in library["start_delta"]]
        out["distance"] = float(library["start_distance"])
    if library.get("answered"):
        out["answered"] = True  # the entry's actions were the answer, as they were
    return out
