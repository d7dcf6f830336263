"""The robot's limit filter (:mod:`ros_difftransfer.tasks.limits`) traced in JAX.

The simulator runs every action sequence it is given through it before the physics, so what it
simulates is what a controller would run, and an optimiser's gradient goes through the filter:
no optimiser can step outside the limits, and none is pushed by a loss it cannot change."""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from ros_difftransfer.tasks.limits import ArrayOps, JointLimits, filter_step, spline_matrices

JAX = ArrayOps(jnp, jax.lax.stop_gradient, lambda body, n, init: jax.lax.fori_loop(0, n, lambda _, x: body(x), init))


def limit_filter(limits: JointLimits, h: float, steps: int) -> Callable[[jnp.ndarray, jnp.ndarray], jnp.ndarray]:
    """actions (T, m), q0 (m,) -> the filtered actions (T, m), as `tasks.limits.limit_actions`."""
    limits.check_step(h)
    sv, sa = (jnp.asarray(s) for s in spline_matrices(steps, h))
    after = jnp.arange(steps - 1, -1, -1, dtype=float)
    bounds = tuple(jnp.asarray(b) for b in limits.filter_bounds(h))

    def apply(actions: jnp.ndarray, q0: jnp.ndarray) -> jnp.ndarray:
        y = jnp.concatenate([q0[None], actions], axis=0)
        yd, ydd = sv @ y, sa @ y

        def body(state: tuple, xs: tuple) -> tuple[tuple, jnp.ndarray]:
            r, rd, rdd, rdd_next, n = xs
            state = filter_step(JAX, bounds, h, state, (r, rd, rdd, rdd_next), n)
            return state, state[0]

        zero = jnp.zeros_like(q0)
        _, out = jax.lax.scan(body, (q0, zero, zero), (y[:-1], yd[:-1], ydd[:-1], ydd[1:], after))
        return out

    return apply
