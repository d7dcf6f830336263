"""This project's transfer step: where the gradient is informative its Adam direction is tried at
several step sizes in one batched rollout (with random perturbations beside them); where it is
zero, cross-entropy sampling around the best actions until a sample moves the object, then
gradients again."""

from __future__ import annotations

import math
from collections.abc import Generator
from typing import Any

import numpy as np
import optax

from ros_difftransfer.sim.knots import KnotSpace
from ros_difftransfer.sim.lockstep import Gradient, Judge, Rollouts, SimRequest, drive
from ros_difftransfer.sim.sampling_settings import Sampling
from ros_difftransfer.sim.simulator import Simulator
from ros_difftransfer.sim.transfer_step import LOCAL_SIGMA, StepOptions, TransferResult


def sampling_transfer_step(
    sim: Simulator, actions_init: np.ndarray, delta_next: np.ndarray, *, sampling: Sampling = Sampling(), **options: Any
) -> TransferResult:
    """Adapt `actions_init` to `delta_next`: gradients where they inform, sampling where they are
    zero; `options` are :class:`StepOptions`' (n_epoch, learning_rate, eps_t, knots, should_stop).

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
    return drive(sampling_step(sim, actions_init, delta_next, StepOptions(**options), sampling), sim)


def sampling_step(
    sim: Any,
    actions_init: np.ndarray,
    delta_next: np.ndarray,
    options: StepOptions,
    sampling: Sampling = Sampling(),
) -> Generator[SimRequest, Any, TransferResult]:
    """`sampling_transfer_step` as a generator of its simulator requests (``lockstep``); `sim`
    gives the task, the actuator ranges and the action check, and is never called."""
    eps, learning_rate = options.resolved(sim.task, 1)
    n_epoch = options.n_epoch
    delta = np.asarray(delta_next, float)
    space = KnotSpace.around(
        sim.check_actions(actions_init), options.knots, sim.ctrl_low, sim.ctrl_high, sim.task.robot.scale
    )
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
        if options.stopped():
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
