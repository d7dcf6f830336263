"""The solver port in this process: a task's jitted MJX functions behind :class:`~.solver.SolverPort`."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from ros_difftransfer.search.hops import StepRequest
from ros_difftransfer.search.result import Cost
from ros_difftransfer.sim.lockstep import BatchShapes, LockstepStats, default_ratio
from ros_difftransfer.sim.sampling_step import sampling_transfer_step
from ros_difftransfer.sim.simulator import Simulator
from ros_difftransfer.sim.step_batch import transfer_step_batch
from ros_difftransfer.sim.transfer_step import TransferResult, transfer_step


class LocalSolver:
    """The solver port in this process: the task's jitted MJX functions (one Simulator per task).

    `transfer_step` runs :func:`ros_difftransfer.sim.transfer_step.transfer_step` with the run's
    step size, ε_t, knots and local sampler settings (`step_options`), stopping when
    `should_stop()` turns true."""

    def __init__(
        self,
        sim: Simulator,
        *,
        learning_rate: float | None = None,
        eps_t: float | None = None,
        knots: int = 16,
        should_stop: Callable[[], bool] | None = None,
    ) -> None:
        self.sim = sim
        self.task = self.sim.task
        self.T, self.m = self.sim.T, self.sim.m
        self.ctrl_low, self.ctrl_high = self.sim.ctrl_low, self.sim.ctrl_high
        self.learning_rate, self.eps_t, self.knots = learning_rate, eps_t, int(knots)
        self.should_stop = should_stop
        self.cost = Cost()
        self.batch_width: int | None = None  # transfer_steps' padded width (None: the number of steps)

    def transfer_step(self, step: StepRequest) -> TransferResult:
        t0 = time.perf_counter()
        kwargs = dict(
            n_epoch=step.max_iterations,
            learning_rate=self.learning_rate,
            eps_t=self.eps_t if step.eps_t is None else step.eps_t,
            knots=self.knots,
            should_stop=self.should_stop,
        )
        if step.sampling is None:
            out = transfer_step(self.sim, step.actions, step.delta_next, **kwargs)
        else:
            out = sampling_transfer_step(self.sim, step.actions, step.delta_next, sampling=step.sampling, **kwargs)
        self.cost.add_step(out, self.T, time.perf_counter() - t0)
        return out

    def transfer_steps(self, requests: Sequence[StepRequest]) -> list[TransferResult]:
        """The steps as one `transfer_step_batch` (one alone: `transfer_step`, exactly), padded to
        `batch_width` rows (so that a batch's shapes do not follow its size); the cost account
        counts the batch's shared simulator calls once."""
        if len(requests) == 1:
            return [self.transfer_step(requests[0])]
        t0 = time.perf_counter()
        stats = LockstepStats()
        width = max(self.batch_width or 0, len(requests))
        unit = max((r.sampling.population for r in requests if r.sampling is not None), default=1)
        out = transfer_step_batch(
            self.sim,
            [r.actions for r in requests],
            [r.delta_next for r in requests],
            n_epoch=[int(r.max_iterations) for r in requests],
            eps_t=[self.eps_t if r.eps_t is None else r.eps_t for r in requests],
            sampling=[r.sampling for r in requests],
            learning_rate=self.learning_rate,
            knots=self.knots,
            should_stop=self.should_stop,
            stats=stats,
            shapes=BatchShapes(width, unit, default_ratio(width)),
        )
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
