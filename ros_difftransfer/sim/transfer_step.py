"""Algorithm 1 (transferStep): the paper's gradient step, and this project's step that samples
where the gradient is zero.

Both adapt the actions of one sub-task to the next sub-task Δs_{i+1} through the simulator and
judge success by replaying the actions they return:
- `transfer_step` (the paper's): Adam on L_task's gradient. Non-finite gradients are detected,
  counted and never applied; a zero gradient (the fingertip misses the object) ends it.
- `sampling_transfer_step`: where the gradient is informative, its Adam direction tried at
  several step sizes in one batched rollout (with random perturbations beside them); where it
  is zero, cross-entropy sampling around the best actions until a sample moves the object,
  then gradients again.

Each is written once, as a generator of its simulator requests (`plain_step`, `sampling_step`;
see ``lockstep``): `transfer_step` and `sampling_transfer_step` drive one with the simulator's
unbatched calls, `transfer_step_batch` drives K of them in lockstep, one batched gradient and one
batched rollout per iteration for all.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import optax

from ros_difftransfer.sim.knots import KnotSpace, knot_basis
from ros_difftransfer.sim.lockstep import (
    BatchShapes,
    Gradient,
    Judge,
    Lockstep,
    LockstepStats,
    Rollouts,
    SimRequest,
    default_ratio,
    drive,
)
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


def transfer_step(
    sim: Simulator,
    actions_init: np.ndarray,
    delta_next: np.ndarray,
    *,
    n_epoch: int = DEFAULT_N_EPOCH,
    learning_rate: float | None = None,
    eps_t: float | None = None,
    knots: int = DEFAULT_KNOTS,
    should_stop: Callable[[], bool] | None = None,
) -> TransferResult:
    """Adapt `actions_init` (T, m) to the sub-task `delta_next` (Algorithm 1).

    Runs at most `n_epoch` Adam steps on L_task (in the knot basis, see `knot_basis`), stopping
    as soon as a rollout's L_task ≤ ε_t. A step into a zero or non-finite gradient is undone
    and the step size halved (at most MAX_BACKOFFS times); non-finite gradients are counted
    and never applied. `learning_rate` and `eps_t` default to the task's.
    The returned actions are the last ones whose rollout was evaluated (never an unevaluated
    update), and `success` comes from replaying them.
    """
    return drive(
        plain_step(
            sim,
            actions_init,
            delta_next,
            n_epoch=n_epoch,
            learning_rate=learning_rate,
            eps_t=eps_t,
            knots=knots,
            should_stop=should_stop,
        ),
        sim,
    )


def plain_step(
    sim: Any,
    actions_init: np.ndarray,
    delta_next: np.ndarray,
    *,
    n_epoch: int = DEFAULT_N_EPOCH,
    learning_rate: float | None = None,
    eps_t: float | None = None,
    knots: int = DEFAULT_KNOTS,
    should_stop: Callable[[], bool] | None = None,
) -> Generator[SimRequest, Any, TransferResult]:
    """`transfer_step` as a generator of its simulator requests (``lockstep``); `sim` gives the
    task, the actuator ranges and the action check, and is never called."""
    eps = default_eps_t(sim.task) if eps_t is None else float(eps_t)
    learning_rate = sim.task.learning_rate if learning_rate is None else float(learning_rate)
    if n_epoch < 0 or not math.isfinite(learning_rate) or learning_rate <= 0:
        raise ValueError(f"n_epoch must be ≥ 0 and learning_rate > 0, got {n_epoch}, {learning_rate}")
    delta = np.asarray(delta_next, float)
    base = sim.check_actions(actions_init).copy()
    w = knot_basis(base.shape[0], min(knots, base.shape[0]))
    scale = sim.task.robot.scale
    theta = np.zeros((w.shape[1], base.shape[1]))
    actions = base
    lr = learning_rate
    opt = optax.adam(lr)
    state = opt.init(theta)
    iterations = nonfinite = backoffs = 0
    reason = "n_epoch reached"
    best = (math.inf, actions.copy(), theta.copy())
    for _ in range(n_epoch):
        if should_stop is not None and should_stop():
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


@dataclass(frozen=True)
class Sampling:
    """Settings of `sampling_transfer_step`: each batched rollout holds `population` sequences,
    `line_steps` of them on the gradient's line; CEM keeps `elites`; σ in joint-target radians
    per knot; `seed` makes the step reproducible."""

    population: int = 32
    elites: int = 8
    sigma: float = 0.08
    line_steps: int = 8
    seed: int = 0

    def __post_init__(self) -> None:
        if not (
            2 <= self.population
            and 1 <= self.elites <= self.population
            and 1 <= self.line_steps < self.population
            and self.sigma > 0
        ):
            raise ValueError(
                f"Sampling needs population >= 2, 1 <= elites <= population, "
                f"1 <= line_steps < population and sigma > 0; got {self}"
            )


LOCAL_SIGMA = 0.02  # σ of the perturbations beside the gradient's line, joint-target radians per knot


def sampling_transfer_step(
    sim: Simulator,
    actions_init: np.ndarray,
    delta_next: np.ndarray,
    *,
    n_epoch: int = DEFAULT_N_EPOCH,
    learning_rate: float | None = None,
    eps_t: float | None = None,
    knots: int = DEFAULT_KNOTS,
    sampling: Sampling = Sampling(),
    should_stop: Callable[[], bool] | None = None,
) -> TransferResult:
    """Adapt `actions_init` to `delta_next`: gradients where they inform, sampling where they are zero.

    Every iteration is one simulator call, at most `n_epoch` of them, stopping as soon as the
    best L_task ≤ ε_t. The first is a batch of `population` rollouts: the initial actions and
    perturbations of σ around them. Then, from the best actions so far:
    - a value_and_grad; if the gradient is finite and not zero, the next call is a batch of
      the Adam update (learning rate `learning_rate`) scaled by `line_steps` step multipliers
      plus perturbations of LOCAL_SIGMA; the winning multiplier is kept and a step that
      improves nothing quarters it;
    - if it is zero (no contact) or not finite, or the first batch scored all the same, CEM
      generations (the elites' mean and σ; while every sample scores the same the mean
      random-walks and σ stays) until one sample changes L_task, then value_and_grad again.
    Only a batch's best sample can replace the best actions, and only when it lowers L_task, so
    the result never ends worse than `actions_init`; `success` comes from replaying it.
    """
    return drive(
        sampling_step(
            sim,
            actions_init,
            delta_next,
            n_epoch=n_epoch,
            learning_rate=learning_rate,
            eps_t=eps_t,
            knots=knots,
            sampling=sampling,
            should_stop=should_stop,
        ),
        sim,
    )


def sampling_step(
    sim: Any,
    actions_init: np.ndarray,
    delta_next: np.ndarray,
    *,
    n_epoch: int = DEFAULT_N_EPOCH,
    learning_rate: float | None = None,
    eps_t: float | None = None,
    knots: int = DEFAULT_KNOTS,
    sampling: Sampling = Sampling(),
    should_stop: Callable[[], bool] | None = None,
) -> Generator[SimRequest, Any, TransferResult]:
    """`sampling_transfer_step` as a generator of its simulator requests (``lockstep``); `sim`
    gives the task, the actuator ranges and the action check, and is never called."""
    eps = default_eps_t(sim.task) if eps_t is None else float(eps_t)
    learning_rate = sim.task.learning_rate if learning_rate is None else float(learning_rate)
    if n_epoch < 1 or not math.isfinite(learning_rate) or learning_rate <= 0:
        raise ValueError(f"n_epoch must be >= 1 and learning_rate > 0, got {n_epoch}, {learning_rate}")
    delta = np.asarray(delta_next, float)
    space = KnotSpace.around(sim.check_actions(actions_init), knots, sim.ctrl_low, sim.ctrl_high, sim.task.robot.scale)
    rng = np.random.default_rng(sampling.seed)
    deltas = np.repeat(delta[None], sampling.population, axis=0)
    shape = space.shape
    counts = {"calls": 0, "grads": 0, "rollouts": 0, "nonfinite": 0}

    def evaluate(thetas: np.ndarray) -> Generator[SimRequest, Any, np.ndarray]:
        losses, _ = yield Rollouts(space.actions(thetas), deltas)
        counts["calls"] += 1
        counts["rollouts"] += len(thetas)
        return np.where(np.isfinite(losses), losses, np.inf)

    theta = np.zeros(shape)
    first = theta + sampling.sigma * rng.standard_normal((sampling.population, *shape))
    first[0] = theta
    losses = yield from evaluate(first)
    order = np.argsort(losses, kind="stable")
    theta, loss = first[order[0]].copy(), float(losses[order[0]])
    mean, std = theta.copy(), np.full(shape, sampling.sigma)
    opt = optax.adam(learning_rate)
    state = opt.init(theta)
    # A first batch that scored all the same (no perturbation touches the object) says the
    # gradient there is zero: sample for contact without spending a value_and_grad on it.
    multiplier, gradient_mode, flat_loss = 1.0, not bool(np.all(losses == losses[0])), loss
    reason = "n_epoch reached"
    while loss > eps:
        if counts["calls"] >= n_epoch:
            break
        if should_stop is not None and should_stop():
            reason = "stopped"
            break
        line = np.zeros((0, *shape))
        multipliers = np.zeros(0)
        if gradient_mode:
            value, grad = yield Gradient(space.actions(theta), delta)
            counts["calls"] += 1
            counts["grads"] += 1
            counts["rollouts"] += 1
            g = space.theta_grad(grad)
            finite = math.isfinite(value) and bool(np.all(np.isfinite(g)))
            counts["nonfinite"] += not finite
            if finite and np.any(g):
                updates, state = opt.update(g, state, theta)
                multipliers = multiplier * 2.0 ** np.arange(-2, sampling.line_steps - 2)
                line = theta + multipliers[:, None, None] * np.asarray(updates)[None]
                center, spread = theta, LOCAL_SIGMA
            else:
                gradient_mode, flat_loss = False, loss
                mean, std = theta.copy(), np.full(shape, sampling.sigma)
            if counts["calls"] >= n_epoch:
                break
        if not gradient_mode:
            center, spread = mean, std
        noise = center + spread * rng.standard_normal((sampling.population - len(line), *shape))
        batch = np.concatenate([line, noise])
        losses = yield from evaluate(batch)
        order = np.argsort(losses, kind="stable")
        k = int(order[0])
        if not gradient_mode:
            elite = batch[order[: sampling.elites]]
            mean = elite.mean(axis=0)
            # Elites of a batch that scored all the same carry no information: keep σ, so the
            # search for contact does not narrow while it random-walks.
            flat = bool(np.all(losses[order[: sampling.elites]] == losses[k]))
            std = np.full(shape, sampling.sigma) if flat else np.maximum(elite.std(axis=0), 1e-3)
        if losses[k] < loss:
            if k < len(line):
                multiplier = float(multipliers[k])
            theta, loss = batch[k].copy(), float(losses[k])
            if not gradient_mode and loss < flat_loss:
                gradient_mode, multiplier = True, 1.0
                state = opt.init(theta)
        elif len(line):
            multiplier = max(multiplier / 4.0, 1e-3)
    if loss <= eps:
        reason = "converged"
    actions = space.actions(theta)
    traj = yield Judge(actions, delta)
    return TransferResult(
        loss=traj.loss,
        success=bool(traj.loss <= eps),
        actions=actions,
        trajectory=traj,
        iterations=counts["calls"],
        distance=sim.task.distance(float(traj.object_joint[-1])),
        nonfinite_gradients=counts["nonfinite"],
        rollouts=counts["rollouts"] + 1,
        reason=reason,
        gradient_evals=counts["grads"],
        batched_calls=counts["calls"] + 1,
    )


def step_generator(
    sim: Any,
    actions_init: np.ndarray,
    delta_next: np.ndarray,
    *,
    n_epoch: int = DEFAULT_N_EPOCH,
    learning_rate: float | None = None,
    eps_t: float | None = None,
    knots: int = DEFAULT_KNOTS,
    sampling: Sampling | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> Generator[SimRequest, Any, TransferResult]:
    """The generator of one transfer step: the paper's (`sampling` None) or the sampling one."""
    kwargs = dict(n_epoch=n_epoch, learning_rate=learning_rate, eps_t=eps_t, knots=knots, should_stop=should_stop)
    if sampling is None:
        return plain_step(sim, actions_init, delta_next, **kwargs)
    return sampling_step(sim, actions_init, delta_next, sampling=sampling, **kwargs)


def _per_element(value: Any, k: int, name: str, scalar: tuple[type, ...]) -> list[Any]:
    """`value` as k per-element values: a scalar (or None) broadcast, else a sequence of k."""
    if value is None or isinstance(value, scalar):
        return [value] * k
    values = list(value)
    if len(values) != k:
        raise ValueError(f"transfer_step_batch: {name} has {len(values)} values for {k} elements")
    return values


def transfer_step_batch(
    sim: Simulator,
    actions_init: Sequence[np.ndarray] | np.ndarray,
    delta_next: Sequence[Any] | np.ndarray,
    *,
    n_epoch: int | Sequence[int] = DEFAULT_N_EPOCH,
    learning_rate: float | None = None,
    eps_t: float | None | Sequence[float | None] = None,
    knots: int = DEFAULT_KNOTS,
    sampling: Sampling | None | Sequence[Sampling | None] = None,
    should_stop: Callable[[], bool] | None = None,
    shapes: BatchShapes | None = None,
    stats: LockstepStats | None = None,
) -> list[TransferResult]:
    """K transfer steps together: element i adapts `actions_init[i]` to `delta_next[i]`.

    Each element is the step that `transfer_step` (its `sampling` None) or
    `sampling_transfer_step` runs, with its own n_epoch, ε_t, sampling settings, Adam state,
    backoff and stopping; every iteration gathers the pending gradients of all elements into
    one vmapped value_and_grad and their rollouts (and judging replays) into one batched
    rollout (``lockstep.Lockstep``), so an element's result is the one its separate step gives
    (up to the last bits where vmapped XLA rounds differently). `n_epoch`, `eps_t` and
    `sampling` are one value for all or one per element. `shapes`: the padded batch sizes
    (default: width K, the largest population as the rollout unit, the backend's ratio);
    `stats`, if given, gets what was called added to it.
    """
    actions = [np.asarray(a, float) for a in actions_init]
    deltas = [np.asarray(d, float) for d in delta_next]
    k = len(actions)
    if len(deltas) != k:
        raise ValueError(f"transfer_step_batch: {k} action sequences but {len(deltas)} deltas")
    if k == 0:
        return []
    epochs = _per_element(n_epoch, k, "n_epoch", (int, np.integer))
    epss = _per_element(eps_t, k, "eps_t", (float, int, np.floating))
    samplings = _per_element(sampling, k, "sampling", (Sampling,))
    if shapes is None:
        unit = max((s.population for s in samplings if s is not None), default=1)
        shapes = BatchShapes(k, unit, default_ratio(k))
    gens = [
        step_generator(
            sim,
            a,
            d,
            n_epoch=int(n),
            learning_rate=learning_rate,
            eps_t=e,
            knots=knots,
            sampling=smp,
            should_stop=should_stop,
        )
        for a, d, n, e, smp in zip(actions, deltas, epochs, epss, samplings, strict=True)
    ]
    engine = Lockstep(sim, shapes)
    jobs = [engine.add(g) for g in gens]
    engine.run()
    if stats is not None:
        for name, value in engine.stats.__dict__.items():
            setattr(stats, name, getattr(stats, name) + value)
    for job in jobs:
        if job.error is not None:
            raise job.error
    return [job.result for job in jobs]
