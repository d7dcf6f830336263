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
from typing import TYPE_CHECKING, Protocol

import numpy as np

from ros_difftransfer.search.hops import HopOutcome, StepRequest
from ros_difftransfer.search.result import Cost

if TYPE_CHECKING:
    from ros_difftransfer.tasks import Task


class SolverPort(Protocol):
    """The simulator as a method sees it: Algorithm 1 hops, batched rollouts and gradients.

    ``transfer_step`` is the injected hop of the path searches (``hops.HopFn``): one
    :class:`~.hops.StepRequest` run and its outcome. `rollout_batch` returns L_task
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

    def transfer_step(self, step: StepRequest) -> HopOutcome: ...

    def transfer_steps(self, steps: Sequence[StepRequest]) -> list[HopOutcome]: ...

    def rollout_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def value_and_grad_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...
