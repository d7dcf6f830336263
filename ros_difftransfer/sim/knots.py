"""The action space every optimiser searches: a smooth offset in a piecewise-linear knot basis.

An optimiser changes an action sequence A (T, m) only through an offset θ (K, m) on K evenly
spaced knots, A = clip(A_init + W θ) within the actuators' ranges (W, the (T, K) hat-function
basis). The gradient methods, the samplers and MAML share it. No JAX here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def knot_basis(steps: int, knots: int) -> np.ndarray:
    """W (T, K): piecewise-linear hat functions on K evenly spaced knots over T control steps.

    transfer_step optimises an offset θ (K, m) with A = A_init + W θ: the update stays smooth in
    time, so the optimiser does not chase the contact events of single control steps, and
    dL/dθ = Wᵀ dL/dA comes from the same gradient. knots = T gives back the plain T x m update.
    """
    if not 2 <= knots <= steps:
        raise ValueError(f"knots must be in [2, T={steps}], got {knots}")
    if knots == steps:
        return np.eye(steps)
    t = np.arange(steps) / (steps - 1) * (knots - 1)
    return np.maximum(0.0, 1.0 - np.abs(t[:, None] - np.arange(knots)[None, :]))


@dataclass(frozen=True)
class KnotSpace:
    """θ (K, m) -> A = clip(A_init + W (θ ⊙ s), low, high): the space every optimiser here
    searches; s (m,) is each actuator's step scale (`tasks.Robot.action_scale`, 1 for an arm
    joint), so one unit of θ is a radian at an arm joint and a few millimetres at a finger."""

    base: np.ndarray
    basis: np.ndarray
    low: np.ndarray
    high: np.ndarray
    scale: np.ndarray | None = None

    @classmethod
    def around(
        cls, actions: np.ndarray, knots: int, low: np.ndarray, high: np.ndarray, scale: np.ndarray | None = None
    ) -> KnotSpace:
        base = np.asarray(actions, float)
        return cls(
            base,
            knot_basis(base.shape[0], min(knots, base.shape[0])),
            np.asarray(low),
            np.asarray(high),
            None if scale is None else np.asarray(scale, float),
        )

    @property
    def step_scale(self) -> np.ndarray:
        return np.ones(self.base.shape[1]) if self.scale is None else self.scale

    def theta_grad(self, grad: np.ndarray) -> np.ndarray:
        """dL/dθ (K, m) from dL/dA (T, m)."""
        return (self.basis.T @ grad) * self.step_scale

    @property
    def shape(self) -> tuple[int, int]:
        return self.basis.shape[1], self.base.shape[1]

    def actions(self, theta: np.ndarray) -> np.ndarray:
        """Actions (..., T, m) of offsets (..., K, m)."""
        return np.clip(
            self.base + np.einsum("tk,...km->...tm", self.basis, theta * self.step_scale), self.low, self.high
        )
