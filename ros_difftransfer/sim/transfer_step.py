"""Algorithm 1 (transferStep), the paper's gradient step: Adam on L_task's gradient, adapting the
actions of one sub-task to the next sub-task Δs_{i+1} through the simulator, success judged by
replaying the actions it returns. Non-finite gradients are detected, counted and never applied;
a zero gradient (the fingertip misses the object) ends it.

It is written once, as a generator of its simulator requests (`plain_step`; see ``lockstep``):
`transfer_step` drives it with the simulator's unbatched calls, :mod:`.step_batch` drives K
steps in lockstep. This project's step that samples where the gradient is zero is
:mod:`.sampling_step`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Generator
from dataclasses import dataclass
from typing import Any

import numpy as np
import optax

from ros_difftransfer.sim.knots import knot_basis
from ros_difftransfer.sim.lockstep import Gradient, Judge, SimRequest, drive
from ros_difftransfer.sim.simulator import Simulator, Trajectory
from ros_difftransfer.tasks import Task

DEFAULT_N_EPOCH = 60
DEFAULT_KNOTS = 16
MAX_BACKOFFS = 4


def default_eps_t(task: Task) -> float:
    """ε_t: L_task at which a sub-task counts as reached; d ≤ 0.3 x the success threshold."""
    return (0.3 * task.success_threshold) ** 2


def default_eps_final(task: Task) -> float:
    """ε_final: L_task to which a reached target is refined; d ≤ 0.1 x the success threshold."""
    return (0.1 * task.success_threshold) ** 2


@dataclass
class TransferResult:
    """What transferStep returns: L_task, X (success), the actions and their trajectory (the judging
    rollout; where transfer_step_batch batched it, the object joint alone and no robot rows)."""

    loss: float
    success: bool
    actions: np.ndarray
    trajectory: Trajectory
    iterations: int  # gradient evaluations used
    distance: float  # d of the replayed actions, task unit
    nonfinite_gradients: int
    rollouts: int  # simulated rollouts (gradient passes, sampled rollouts and the judging replay)
    reason: str  # "converged", "n_epoch reached", "zero gradient", "stopped", "non-finite gradients"
    gradient_evals: int = -1  # value_and_grads among the iterations (-1: all of them)
    batched_calls: int = -1  # calls into the simulator (-1: one per iteration plus the judging replay)

    def __post_init__(self) -> None:
        if self.gradient_evals < 0:
            self.gradient_evals = self.iterations
        if self.batched_calls < 0:
            self.batched_calls = self.iterations + 1


@dataclass(frozen=True)
class StepOptions:
    """What every kind of transfer step is told besides its actions and Δs: at most `n_epoch`
    simulator calls, Adam's `learning_rate` and ε_t (None: the task's), the `knots` of its
    basis, and `should_stop`, asked before each call."""

    n_epoch: int = DEFAULT_N_EPOCH
    learning_rate: float | None = None
    eps_t: float | None = None
    knots: int = DEFAULT_KNOTS
    should_stop: Callable[[], bool] | None = None

    def resolved(self, task: Task, least_epochs: int) -> tuple[float, float]:
        """(ε_t, learning rate) for `task`, its defaults filled in; a ValueError unless n_epoch ≥
        `least_epochs` and the learning rate is finite and > 0."""
        eps = default_eps_t(task) if self.eps_t is None else float(self.eps_t)
        learning_rate = task.learning_rate if self.learning_rate is None else float(self.learning_rate)
        if self.n_epoch < least_epochs or not math.isfinite(learning_rate) or learning_rate <= 0:
            raise ValueError(
                f"n_epoch must be >= {least_epochs} and learning_rate > 0, got {self.n_epoch}, {learning_rate}"
            )
        return eps, learning_rate

    def stopped(self) -> bool:
        """Whether `should_stop` says to stop now."""
        return self.should_stop is not None and self.should_stop()


def transfer_step(sim: Simulator, actions_init: np.ndarray, delta_next: np.ndarray, **options: Any) -> TransferResult:
    """Adapt `actions_init` (T, m) to the sub-task `delta_next` (Algorithm 1); `options` are
    :class:`StepOptions`' (n_epoch, learning_rate, eps_t, knots, should_stop).

    Runs at most `n_epoch` Adam steps on L_task (in the knot basis, see `knot_basis`), stopping
    as soon as a rollout's L_task ≤ ε_t. A step into a zero or non-finite gradient is undone
    and the step size halved (at most MAX_BACKOFFS times); non-finite gradients are counted
    and never applied. `learning_rate` and `eps_t` default to the task's.
    The returned actions are the last ones whose rollout was evaluated (never an unevaluated
    update), and `success` comes from replaying them.
    """
    return drive(plain_step(sim, actions_init, delta_next, StepOptions(**options)), sim)


def plain_step(
    sim: Any, actions_init: np.ndarray, delta_next: np.ndarray, options: StepOptions
) -> Generator[SimRequest, Any, TransferResult]:
    """`transfer_step` as a generator of its simulator requests (``lockstep``); `sim` gives the
    task, the actuator ranges and the action check, and is never called."""
    eps, lr = options.resolved(sim.task, 0)
    delta = np.asarray(delta_next, float)
    base = sim.check_actions(actions_init).copy()
    w = knot_basis(base.shape[0], min(options.knots, base.shape[0]))
    scale = sim.task.robot.scale
    theta = np.zeros((w.shape[1], base.shape[1]))
    actions = base
    opt = optax.adam(lr)
    state = opt.init(theta)
    iterations = nonfinite = backoffs = 0
    reason = "n_epoch reached"
    best = (math.inf, actions.copy(), theta.copy())
    for _ in range(options.n_epoch):
        if options.stopped():
            reason = "stopped"
            break
        loss, grad = yield Gradient(actions, delta)
        iterations += 1
        finite = math.isfinite(loss) and bool(np.all(np.isfinite(grad)))
        nonfinite += not finite
        if finite and loss < best[0]:
            best = (loss, actions.copy(), theta.copy())
        if finite and loss <= eps:
            reason = "converged"
            break
        if not finite or not np.any(grad):
            # A step that lost contact (zero gradient) or reached a non-finite state is undone:
            # back to the best actions so far with half the step size. At the start there is
            # nothing to undo: the actions never touch the object.
            if iterations == 1 or backoffs >= MAX_BACKOFFS:
                reason = "zero gradient" if finite else "non-finite gradients"
                break
            backoffs += 1
            lr *= 0.5
            theta = best[2].copy()
            actions = best[1].copy()
            opt = optax.adam(lr)
            state = opt.init(theta)
            continue
        updates, state = opt.update((w.T @ grad) * scale, state, theta)
        theta = np.asarray(optax.apply_updates(theta, updates))
        actions = np.clip(base + w @ (theta * scale), sim.ctrl_low, sim.ctrl_high)
    final = best[1]
    traj = yield Judge(final, delta)
    q_final = float(traj.object_joint[-1])
    return TransferResult(
        loss=traj.loss,
        success=bool(traj.loss <= eps),
        actions=final,
        trajectory=traj,
        iterations=iterations,
        distance=sim.task.distance(q_final),
        nonfinite_gradients=nonfinite,
        rollouts=iterations + 1,
        reason=reason,
    )


LOCAL_SIGMA = 0.02  # σ of the perturbations beside the gradient's line, joint-target radians per knot
