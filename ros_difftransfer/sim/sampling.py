"""Sampling-based optimisers of an action sequence on the same simulator: CEM and MPPI.

Both search the same space as transfer_step: an offset θ (K, m) in the piecewise-linear knot
basis W (T, K) on top of the initial actions, A = clip(A_init + W θ) within the actuators'
ranges, and both evaluate a whole population with one batched rollout (`rollout_batch`,
vmapped MJX in this process, the sim node's ``~/rollout_batch`` through ROS). Each generation
holds the current mean itself, so the best L_task never gets worse; a run stops at the first
generation whose best L_task is ≤ `eps`.

CEM (cross-entropy method): the next mean and per-coordinate σ are those of the `elites`
lowest-loss samples. MPPI (model-predictive path integral): the next mean is the samples'
average weighted by exp(-(L - L_min) / λ), with λ = `temperature` x the population's loss
spread, so its update does not depend on the loss's unit; σ stays fixed.

The updates are a few lines of NumPy over one batched rollout; evosax would add flax and chex
and its own JAX pins for the same arithmetic, and cma is CMA-ES (not the CEM/MPPI peers of
mujoco_mpc), so no library is used here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ros_difftransfer.sim.knots import KnotSpace

RolloutBatch = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
"""(actions (B, T, m), deltas (B, 6)) -> (L_task (B,), final object joint (B,))."""

MIN_SIGMA = 1e-3


@dataclass
class SampleResult:
    """The outcome of a sampling run: the best sample's loss, final object joint and actions."""

    loss: float
    q_final: float
    actions: np.ndarray
    generations: int
    rollouts: int
    reason: str  # "converged", "generations reached", "stopped"


def _run(
    rollout_batch: RolloutBatch,
    space: KnotSpace,
    delta: np.ndarray,
    eps: float,
    population: int,
    sigma: float,
    generations: int,
    rng: np.random.Generator,
    update: Callable[..., tuple[np.ndarray, np.ndarray]],
    should_stop: Callable[[], bool] | None,
) -> SampleResult:
    if population < 2 or generations < 1 or not sigma > 0:
        raise ValueError(
            f"sampling needs population >= 2, generations >= 1 and sigma > 0; got population="
            f"{population}, generations={generations}, sigma={sigma}"
        )
    mean = np.zeros(space.shape)
    std = np.full(space.shape, float(sigma))
    deltas = np.repeat(np.asarray(delta, float)[None], population, axis=0)
    best = SampleResult(np.inf, np.nan, space.actions(mean), 0, 0, "generations reached")
    for generation in range(1, generations + 1):
        if should_stop is not None and should_stop():
            best.reason = "stopped"
            break
        theta = mean + std * rng.standard_normal((population, *space.shape))
        theta[0] = mean
        actions = space.actions(theta)
        losses, q_final = rollout_batch(actions, deltas)
        losses = np.where(np.isfinite(losses), losses, np.inf)
        k = int(np.argmin(losses))
        best.generations, best.rollouts = generation, best.rollouts + population
        if losses[k] < best.loss:
            best.loss, best.q_final, best.actions = float(losses[k]), float(q_final[k]), actions[k]
        if best.loss <= eps:
            best.reason = "converged"
            break
        mean, std = update(theta, losses, std)
    return best


def cem(
    rollout_batch: RolloutBatch,
    space: KnotSpace,
    delta: np.ndarray,
    eps: float,
    *,
    population: int = 64,
    elites: int = 8,
    sigma: float = 0.08,
    generations: int = 60,
    rng: np.random.Generator,
    should_stop: Callable[[], bool] | None = None,
) -> SampleResult:
    """Cross-entropy method: refit mean and σ to the `elites` best samples each generation."""
    if not 1 <= elites <= population:
        raise ValueError(f"CEM needs 1 <= elites <= population, got elites={elites}, population={population}")

    def update(theta: np.ndarray, losses: np.ndarray, std: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        elite = theta[np.argsort(losses, kind="stable")[:elites]]
        return elite.mean(axis=0), np.maximum(elite.std(axis=0), MIN_SIGMA)

    return _run(rollout_batch, space, delta, eps, population, sigma, generations, rng, update, should_stop)


def mppi(
    rollout_batch: RolloutBatch,
    space: KnotSpace,
    delta: np.ndarray,
    eps: float,
    *,
    population: int = 64,
    sigma: float = 0.08,
    temperature: float = 0.1,
    generations: int = 60,
    rng: np.random.Generator,
    should_stop: Callable[[], bool] | None = None,
) -> SampleResult:
    """MPPI: the next mean is the exp(-(L - L_min) / λ)-weighted average of the samples, σ fixed."""
    if not temperature > 0:
        raise ValueError(f"MPPI needs temperature > 0, got {temperature}")

    def update(theta: np.ndarray, losses: np.ndarray, std: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        finite = np.isfinite(losses)
        spread = float(np.ptp(losses[finite])) if finite.sum() > 1 else 0.0
        if spread <= 0:  # every sample scored the same (no contact): a random walk of the mean
            weights = np.full(len(losses), 1.0 / len(losses))
        else:
            weights = np.where(finite, np.exp(-(losses - losses[finite].min()) / (temperature * spread)), 0.0)
            weights /= weights.sum()
        return np.einsum("p,p...->...", weights, theta), std

    return _run(rollout_batch, space, delta, eps, population, sigma, generations, rng, update, should_stop)
