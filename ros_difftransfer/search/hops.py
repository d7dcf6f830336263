"""A hop of the path search: what one transfer step from a sub-task to the next is asked and returns,
why a search ends, and a search's record of its hops (`SearchRecord`), which makes its result."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np

from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.search.result import HopLog, RunResult
from ros_difftransfer.search.task_space import as_delta

if TYPE_CHECKING:
    from ros_difftransfer.sim.sampling_settings import Sampling

METHOD_DIFF_TRANSFER = "diff-transfer"
METHOD_LAMBDA0 = "diff-transfer-lambda0"
METHOD_LINEAR = "linear-interpolation"
REASON_REACHED = "reached target"
REASON_BUDGET = "budget exhausted"
REASON_EXHAUSTED = "candidates exhausted"
REASON_STOPPED = "stopped"
REASON_MAX_DEPTH = "max depth reached"
REASON_HOP_FAILED = "hop failed"


class HopOutcome(Protocol):
    """What one transfer step returns (transfer_step.TransferResult satisfies it)."""

    @property
    def loss(self) -> float:
        """L_task after optimisation."""

    @property
    def success(self) -> bool:
        """Whether L_task reached eps_t, judged by replay."""

    @property
    def actions(self) -> np.ndarray:
        """(T, m) optimised actions."""

    @property
    def iterations(self) -> int:
        """Gradient iterations used."""

    @property
    def distance(self) -> float:
        """The paper's d, in the task's unit."""

    @property
    def rollouts(self) -> int:
        """Simulated rollouts used."""


@dataclass(frozen=True)
class StepRequest:
    """One transfer step asked for: adapt `actions`, which solve the sub-task `delta_start`, to
    `delta_next` within `max_iterations` iterations (min(n_epoch, budget left)), stopping at
    `eps_t` (None: the run's ε_t; the target's refinement sets its own); `sampling` None: the
    paper's gradient step, else the step that samples where the gradient is zero. `delta_start`
    labels the actions it starts from, so a step that runs elsewhere (the transfer node) is told
    where they came from."""

    actions: np.ndarray
    delta_start: np.ndarray
    delta_next: np.ndarray
    max_iterations: int
    eps_t: float | None = None
    sampling: Sampling | None = None


#: One transfer step (a solver port's ``transfer_step``), and several as one batch (its ``transfer_steps``).
HopFn = Callable[[StepRequest], HopOutcome]
HopsFn = Callable[[Sequence[StepRequest]], list[HopOutcome]]


def check_outcome(outcome: HopOutcome, delta: np.ndarray, max_iterations: int) -> tuple[int, float, bool, np.ndarray]:
    """Validated (iterations, loss, success, actions) of one hop, or a ValueError naming the hop."""
    iterations = int(outcome.iterations)
    if not 0 <= iterations <= max_iterations:
        raise ValueError(
            f"hop_fn used {iterations} iterations for Δs={delta.tolist()} but was allowed "
            f"max_iterations={max_iterations}; the transfer step must stop at max_iterations"
        )
    loss = float(outcome.loss)
    if not math.isfinite(loss):
        raise ValueError(
            f"hop_fn returned a non-finite loss ({loss}) for Δs={delta.tolist()}; the transfer "
            f"step must report a finite L_task (e.g. the last finite one) so Q can learn from it"
        )
    actions = np.array(outcome.actions, dtype=float)
    if actions.ndim != 2:
        raise ValueError(f"hop_fn returned actions of shape {actions.shape} for Δs={delta.tolist()}; expected (T, m)")
    return iterations, loss, bool(outcome.success), actions


def check_search_inputs(
    delta_source: np.ndarray, delta_target: np.ndarray, actions_source: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Source, target and source actions as validated float arrays."""
    source = as_delta(delta_source, "Δs_source")
    target = as_delta(delta_target, "Δs_target")
    if source.shape != target.shape:
        raise ValueError(
            f"Δs_source and Δs_target must be task points of one length, got {source.size} and {target.size}"
        )
    actions = np.array(actions_source, dtype=float)
    if actions.ndim != 2:
        raise ValueError(f"actions_source must be a (T, m) array, got shape {actions.shape}")
    return source, target, actions


@dataclass
class SearchRecord:
    """What a search (``path_search``, ``linear_interpolation``) has done so far: its attempts, N,
    the rollouts and backtracks, and the deepest accepted sub-task (its actions, path and hop);
    `result` makes the search's unjudged RunResult of them, the one place the searches make it.

    `actions` and `path` start at the source and are replaced by `reach`; `start` is the
    search's ``time.perf_counter()`` when it began (its wall time counts from there)."""

    method: str
    seed: int
    target: np.ndarray
    config: PathSearchConfig
    actions: np.ndarray
    path: list[np.ndarray]
    on_hop: Callable[[HopLog], None] | None = None
    start: float = field(default_factory=time.perf_counter)
    hops: list[HopLog] = field(default_factory=list)
    iterations: int = 0
    rollouts: int = 0
    backtracks: int = 0
    final_hop: int | None = None

    def count(self, outcome: HopOutcome, delta: np.ndarray, max_iterations: int) -> tuple[int, float, bool, np.ndarray]:
        """One hop's validated (iterations, loss, success, actions) (`check_outcome`), its
        iterations counted in N and its rollouts in the run's."""
        iterations, loss, success, actions = check_outcome(outcome, delta, max_iterations)
        self.iterations += iterations
        self.rollouts += int(outcome.rollouts)
        return iterations, loss, success, actions

    def log(
        self,
        delta: np.ndarray,
        iterations: int,
        loss: float,
        distance: float,
        accepted: bool,
        q_value: float,
        depth: int,
    ) -> HopLog:
        """One attempt, appended to the hops and handed to `on_hop`."""
        hop = HopLog(
            hop_index=len(self.hops),
            delta=delta,
            iterations=iterations,
            loss=loss,
            distance=float(distance),
            accepted=accepted,
            q_value=q_value,
            depth=depth,
        )
        self.hops.append(hop)
        if self.on_hop is not None:
            self.on_hop(hop)
        return hop

    def reach(self, actions: np.ndarray, path: list[np.ndarray], hop: int) -> None:
        """A deeper accepted sub-task (or the target): the result's actions, path and final hop from now on."""
        self.actions, self.path, self.final_hop = actions, path, hop

    def result(self, success: bool, reason: str) -> RunResult:
        """The search's unjudged result as it stands: why it ended, and whether at the target."""
        return RunResult.of_hops(
            method=self.method,
            seed=self.seed,
            delta_target=self.target,
            success=success,
            reason=reason,
            actions=self.actions,
            path=self.path,
            hops=self.hops,
            rollouts=self.rollouts,
            wall_s=time.perf_counter() - self.start,
            config=self.config.to_dict(),
            backtracks=self.backtracks,
            final_hop=self.final_hop,
        )
