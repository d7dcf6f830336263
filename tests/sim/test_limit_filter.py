"""The limit filter traced in JAX: the same sequences as NumPy's, a gradient through it, one compile."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

import ros_difftransfer  # noqa: F401  (float64 before JAX starts)
from ros_difftransfer.sim.limits import limit_filter
from ros_difftransfer.tasks.limits import limit_actions, limit_ratios
from ros_difftransfer.tasks.robots import FRANKA_KITCHEN

jax.config.update("jax_enable_x64", True)
Q0 = np.array([0.625, 0.659, 0.472, -1.625, -1.002, 0.854, 1.371, 0.04, 0.04])
H, T = 0.04, 60


def _walks(n: int) -> np.ndarray:
    rng = np.random.default_rng(5)
    lim = FRANKA_KITCHEN.limits
    walks = Q0 + np.cumsum(rng.normal(0.0, 0.08, (n, T, len(Q0))), axis=1) * FRANKA_KITCHEN.scale
    return np.clip(walks, lim.low, lim.high)


def test_the_traced_filter_makes_the_same_sequences_as_numpy() -> None:
    apply = jax.jit(limit_filter(FRANKA_KITCHEN.limits, H, T))
    for x in _walks(4):
        traced = np.asarray(apply(jnp.asarray(x), jnp.asarray(Q0)))
        np.testing.assert_allclose(traced, limit_actions(x, Q0, FRANKA_KITCHEN.limits, H), atol=1e-9)
        assert max(limit_ratios(traced, Q0, FRANKA_KITCHEN.limits, H).values()) <= 1.0 + 1e-9
    assert apply._cache_size() == 1


def test_a_gradient_goes_through_the_filter_where_the_limits_leave_room() -> None:
    """Moving the last target of a slow sequence moves the filtered end: a finite, nonzero gradient;
    a batch under vmap gets the same."""
    apply = limit_filter(FRANKA_KITCHEN.limits, H, T)
    slow = np.tile(Q0, (T, 1)) + np.linspace(0.0, 0.2, T)[:, None] * np.r_[np.ones(7), np.zeros(2)]

    def end(x: jnp.ndarray) -> jnp.ndarray:
        return apply(x, jnp.asarray(Q0))[-1, 0]

    grad = np.asarray(jax.grad(end)(jnp.asarray(slow)))
    assert np.all(np.isfinite(grad)) and abs(grad[-1, 0]) > 0.1
    batch = jax.vmap(jax.grad(end))(jnp.asarray(np.stack([slow, slow])))
    np.testing.assert_allclose(np.asarray(batch[1]), grad, atol=1e-12)


def test_the_gradient_is_the_filters_own_derivative_where_the_rest_at_the_end_binds() -> None:
    """A sequence still moving at its end: the last steps' turn to rest is the filter's bound
    there, and that bound's own derivative must reach the gradient (the position bounds' bisection,
    which stays out of it, must not take the other bounds' gradient with it): the traced
    directional derivative equals NumPy's central difference."""
    lim = FRANKA_KITCHEN.limits
    apply = limit_filter(lim, H, T)
    moving = np.tile(Q0, (T, 1)) + np.sin(np.linspace(0.0, 3.0, T))[:, None] * 0.3 * np.r_[np.ones(7), np.zeros(2)]
    direction = np.random.default_rng(1).standard_normal(moving.shape) * np.r_[np.ones(7), np.zeros(2)]
    _, traced = jax.jvp(lambda x: apply(x, jnp.asarray(Q0)), (jnp.asarray(moving),), (jnp.asarray(direction),))
    eps = 1e-6
    central = (
        limit_actions(moving + eps * direction, Q0, lim, H) - limit_actions(moving - eps * direction, Q0, lim, H)
    ) / (2 * eps)
    assert np.abs(central[-3:]).max() > 0.1  # the end moves with the sequence
    np.testing.assert_allclose(np.asarray(traced), central, atol=1e-5)
