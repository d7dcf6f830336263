"""Sampling-based optimisers of an action sequence on the same simulator: CEM and MPPI.

Both search the same space as transfer_step: an offset θ (K, m) in the piecewise-linear knot
basis W (T, K) on top of the initial actions, A = clip(A_init + W θ) within the actuators'
ranges, and both evaluate a whole population with one batched rollout (`rollout_batch`,
vmapped MJX in this process, the sim node's ``~/rollout_batch`` through ROS). Each generation
holds the current mean itself, so the best L_task never gets worse; a run stops at the first
generation whose best L_task is ≤ `eps`. One driver, `sample`, runs both; they differ only in
the update rule it is given (`CEM`, `MPPI`).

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
from typing import Protocol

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


class UpdateRule(Protocol):
    """How a sampling run moves its mean and σ after each generation (`CEM`, `MPPI`)."""

    def check(self, population: int) -> None:
        """Raise ValueError when the rule cannot run with `population` samples a generation."""

    def __call__(self, theta: np.ndarray, losses: np.ndarray, std: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The next (mean, σ) from a generation's samples θ (P, K, m), their losses (P,) and σ."""


@dataclass(frozen=True)
class CEM:
    """Cross-entropy method: the next mean and σ are those of the `elites` lowest-loss samples."""

    elites: int = 8

    def check(self, population: int) -> None:
        if not 1 <= self.elites <= population:
            raise ValueError(f"CEM needs 1 <= elites <= population, got elites={self.elites}, population={population}")

    def __call__(self, theta: np.ndarray, losses: np.ndarray, std: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        elite = theta[np.argsort(losses, kind="stable")[: self.elites]]
        return elite.mean(axis=0), np.maximum(elite.std(axis=0), MIN_SIGMA)


@dataclass(frozen=True)
class MPPI:
    """MPPI: the next mean is the exp(-(L - L_min) / λ)-weighted average of the samples, λ =
    `temperature` x the losses' spread; σ stays fixed."""

    temperature: float = 0.1

    def check(self, population: int) -> None:
        if not self.temperature > 0:
            raise ValueError(f"MPPI needs temperature > 0, got {self.temperature}")

    def __call__(self, theta: np.ndarray, losses: np.ndarray, std: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        finite = np.isfinite(losses)
        spread = float(np.ptp(losses[finite])) if finite.sum() > 1 else 0.0
        if spread <= 0:  # every sample scored the same (no contact): a random walk of the mean
            weights = np.full(len(losses), 1.0 / len(losses))
        else:
            weights = np.where(finite, np.exp(-(losses - losses[finite].min()) / (self.temperature * spread)), 0.0)
            weights /= weights.sum()
        return np.einsum("p,p...->...", weights, theta), std


def sample(
    rollout_batch: RolloutBatch,
    space: KnotSpace,
    delta: np.ndarray,
    eps: float,
    rule: UpdateRule,
    *,
    population: int = 64,
    sigma: float = 0.08,
    generations: int = 60,
    rng: np.random.Generator,
    should_stop: Callable[[], bool] | None = None,
) -> SampleResult:
    """A sampling run at `delta` from the knot space's initial actions: each generation `population`
    samples of N(mean, σ²) (the mean itself among them) in one batched rollout, then `rule`'s
    update, until the best L_task ≤ `eps`, `generations` run out or `should_stop()`."""
    rule.check(population)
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
        mean, std = rule(theta, losses, std)
    return best
