"""A hop of the path search: what one transfer step from a sub-task to the next is asked and returns,
and why a search ends."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from ros_difftransfer.search.task_space import as_delta

if TYPE_CHECKING:
    from ros_difftransfer.sim.sampling_step import Sampling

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
    actions = np.array(actions_source, dtype=float)
    if actions.ndim != 2:
        raise ValueError(f"actions_source must be a (T, m) array, got shape {actions.shape}")
    return source, target, actions
