"""The solver port: what a transfer method may ask of the simulator, and what each call cost.

Every method (``ros_difftransfer.methods``) talks to the simulator only through a
:class:`SolverPort`, so the same method runs in this process (:class:`LocalSolver`, the MJX
functions of :mod:`ros_difftransfer.sim`) and through the ROS nodes (the planner's port, whose
calls are services of the transfer and sim nodes). A port keeps one ``result.Cost`` account of
everything it simulated, which the run reports beside the paper's N.

No ROS here; JAX only inside :class:`LocalSolver`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from ros_difftransfer.result import Cost

if TYPE_CHECKING:
    from ros_difftransfer.path_search import HopOutcome
    from ros_difftransfer.sim import Simulator
    from ros_difftransfer.transfer_step import Sampling, TransferResult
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

    def transfer_step(self, actions: np.ndarray, delta_start: np.ndarray, delta_next: np.ndarray,
                      max_iterations: int, eps_t: float | None = None,
                      sampling: Sampling | None = None) -> HopOutcome: ...

    def transfer_steps(self, requests: Sequence[StepRequest]) -> list[HopOutcome]: ...

    def rollout_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def value_and_grad_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


class LocalSolver:
    """The solver port in this process: the task's jitted MJX functions (one Simulator per task).

    `transfer_step` runs :func:`ros_difftransfer.transfer_step.transfer_step` with the run's
    step size, ε_t, knots and local sampler settings (`step_options`), stopping when
    `should_stop()` turns true."""

    def __init__(self, sim: Simulator | str, *, learning_rate: float | None = None, eps_t: float | None = None,
                 knots: int = 16, should_stop: Callable[[], bool] | None = None) -> None:
        from ros_difftransfer.sim import get_simulator

        self.sim = get_simulator(sim) if isinstance(sim, str) else sim
        self.task = self.sim.task
        self.T, self.m = self.sim.T, self.sim.m
        self.ctrl_low, self.ctrl_high = self.sim.ctrl_low, self.sim.ctrl_high
        self.learning_rate, self.eps_t, self.knots = learning_rate, eps_t, int(knots)
        self.should_stop = should_stop
        self.cost = Cost()
        self.batch_width: int | None = None  # transfer_steps' padded width (None: the number of steps)

    def transfer_step(self, actions: np.ndarray, delta_start: np.ndarray, delta_next: np.ndarray,
                      max_iterations: int, eps_t: float | None = None,
                      sampling: Sampling | None = None) -> TransferResult:
        from ros_difftransfer.transfer_step import sampling_transfer_step, transfer_step

        t0 = time.perf_counter()
        kwargs = dict(n_epoch=max_iterations, learning_rate=self.learning_rate,
                      eps_t=self.eps_t if eps_t is None else eps_t, knots=self.knots, should_stop=self.should_stop)
        if sampling is None:
            out = transfer_step(self.sim, actions, delta_next, **kwargs)
        else:
            out = sampling_transfer_step(self.sim, actions, delta_next, sampling=sampling, **kwargs)
        self.cost.add_step(out, self.T, time.perf_counter() - t0)
        return out

    def transfer_steps(self, requests: Sequence[StepRequest]) -> list[TransferResult]:
        """The steps as one `transfer_step_batch` (one alone: `transfer_step`, exactly), padded to
        `batch_width` rows (so that a batch's shapes do not follow its size); the cost account
        counts the batch's shared simulator calls once."""
        from ros_difftransfer.lockstep import BatchShapes, LockstepStats, default_ratio
        from ros_difftransfer.transfer_step import transfer_step_batch

        if len(requests) == 1:
            r = requests[0]
            return [self.transfer_step(r.actions, r.delta_start, r.delta_next, r.max_iterations, r.eps_t, r.sampling)]
        t0 = time.perf_counter()
        stats = LockstepStats()
        width = max(self.batch_width or 0, len(requests))
        unit = max((r.sampling.population for r in requests if r.sampling is not None), default=1)
        out = transfer_step_batch(self.sim, [r.actions for r in requests], [r.delta_next for r in requests],
                                  n_epoch=[int(r.max_iterations) for r in requests],
                                  eps_t=[self.eps_t if r.eps_t is None else r.eps_t for r in requests],
                                  sampling=[r.sampling for r in requests], learning_rate=self.learning_rate,
                                  knots=self.knots, should_stop=self.should_stop, stats=stats,
                                  shapes=BatchShapes(width, unit, default_ratio(width)))
        self.cost.add_steps(out, self.T, stats.calls, time.perf_counter() - t0)
        return out

    def rollout_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A batch of one runs the unbatched compiled rollout (no compile of a batch-1 vmap)."""
        t0 = time.perf_counter()
        actions, deltas = np.asarray(actions, float), np.asarray(deltas, float)
        if len(actions) == 1:
            traj = self.sim.rollout(actions[0], deltas[0])
            losses, q_final = np.array([traj.loss]), traj.object_joint[-1:]
        else:
            losses, q = self.sim.rollout_batch(actions, deltas)
            q_final = q[:, -1]
        self.cost.add_rollouts(len(losses), self.T, time.perf_counter() - t0)
        return losses, q_final

    def value_and_grad_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t0 = time.perf_counter()
        losses, grads = self.sim.value_and_grad_batch(actions, deltas)
        self.cost.add_gradients(len(losses), self.T, time.perf_counter() - t0)
        return losses, grads
