"""The solver port: what a transfer method may ask of the simulator, and what each call cost.

Every method (``ros_difftransfer.methods``) talks to the simulator only through a
:class:`SolverPort`, so the same method runs in this process (:mod:`.local_solver`, the MJX
functions of :mod:`ros_difftransfer.sim.simulator`) and through the ROS nodes (the planner's
port, whose calls are services of the transfer and sim nodes). A port keeps one ``result.Cost``
account of everything it simulated, which the run reports beside the paper's N.

No ROS and no JAX here: the types a method needs to name the port.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from ros_difftransfer.search.result import Cost

if TYPE_CHECKING:
    from ros_difftransfer.search.hops import HopOutcome
    from ros_difftransfer.sim.sampling_step import Sampling
    from ros_difftransfer.tasks import Task


@dataclass(frozen=True)
class StepRequest:
    """One transfer step of a batch (``SolverPort.transfer_steps``): adapt `actions`, which solve
    `delta_start`, to `delta_next` within `max_iterations`, stopping at `eps_t` (None: the run's);
    `sampling` None: the paper's gradient step."""

    actions: np.ndarray
    delta_start: np.ndarray
    delta_next: np.ndarray
    max_iterations: int
    eps_t: float | None = None
    sampling: Sampling | None = None


class SolverPort(Protocol):
    """The simulator as a method sees it: Algorithm 1 hops, batched rollouts and gradients.

    ``transfer_step`` is the injected hop of the path searches (``path_search.HopFn``):
    adapt `actions`, which solve `delta_start`, to `delta_next` within `max_iterations`
    iterations, stopping at `eps_t` (None: the run's); the paper's gradient step, or with
    `sampling` the step that samples where the gradient is zero. `rollout_batch` returns L_task
    and the final object joint (rad or m) of B sequences (B, T, m) at B deltas (B, 6);
    `value_and_grad_batch` L_task and dL/dA (B, T, m). `transfer_steps` runs several transfer
    steps as one batch (in this process: one vmapped gradient per iteration for all) and returns
    their outcomes in order."""

    task: Task
    T: int
    m: int
    ctrl_low: np.ndarray
    ctrl_high: np.ndarray
    cost: Cost

    def transfer_step(
        self,
        actions: np.ndarray,
        delta_start: np.ndarray,
        delta_next: np.ndarray,
        max_iterations: int,
        eps_t: float | None = None,
        sampling: Sampling | None = None,
    ) -> HopOutcome: ...

    def transfer_steps(self, requests: Sequence[StepRequest]) -> list[HopOutcome]: ...

    def rollout_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def value_and_grad_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...
