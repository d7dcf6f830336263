"""A robot's joint limits, and the motion an action sequence stands for.

An action sequence A (T, m) holds the joint positions the robot is to be at by the end of each
control step of h seconds, starting at rest at q0. The motion it stands for, the one a
controller runs, is the clamped cubic spline through q0 and A's rows, at rest at both ends:
velocity and acceleration continuous, jerk constant within a step. Its positions, velocities
and accelerations at the rows are what a JointTrajectory carries (a joint_trajectory_controller's
splines through them give back this curve exactly: a cubic is its own cubic and quintic spline).

`limit_ratios` judges that motion against a robot's limits. `limit_actions` maps any sequence
to the one a limit filter makes of it: it follows the sequence's spline as closely as the limits
let it (error feedback with a triple pole at 0.5, so that a disturbed motion returns without
ringing), brakes in time for the position limits and for rest at the end, and leaves a
sequence whose motion it could have made as it is. The filter's step, `filter_step`, is written
once for NumPy and JAX (`xp`); the simulator traces it (`sim.limits`), so an optimiser's
gradient goes through it and no optimiser can step outside the limits.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ros_difftransfer.bags.records import ActionRecord, TrajectoryRecord


@dataclass(frozen=True)
class JointLimits:
    """Per actuated joint: position range (rad or m), velocity, acceleration and jerk bounds."""

    low: tuple[float, ...]
    high: tuple[float, ...]
    velocity: tuple[float, ...]
    acceleration: tuple[float, ...]
    jerk: tuple[float, ...]

    def __post_init__(self) -> None:
        sizes = {len(x) for x in (self.low, self.high, self.velocity, self.acceleration, self.jerk)}
        if len(sizes) != 1:
            raise ValueError(f"joint limits need one value per joint in each field, got sizes {sorted(sizes)}")
        low, high, v, a, j = self.arrays()
        if np.any(high <= low) or np.any(v <= 0) or np.any(a <= 0) or np.any(j <= 0):
            raise ValueError("joint limits need low < high and positive velocity, acceleration and jerk bounds")

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(low, high, velocity, acceleration, jerk) as float arrays (m,)."""
        low, high, v, a, j = (
            np.asarray(x, float) for x in (self.low, self.high, self.velocity, self.acceleration, self.jerk)
        )
        return low, high, v, a, j

    def share(self, fraction: float) -> JointLimits:
        """These limits with the velocity and acceleration bounds at `fraction` of theirs (0 < f <= 1)."""
        if not 0.0 < fraction <= 1.0:
            raise ValueError(f"a share of the joint limits must be in (0, 1], got {fraction}")
        return dataclasses.replace(
            self,
            velocity=tuple(fraction * v for v in self.velocity),
            acceleration=tuple(fraction * a for a in self.acceleration),
        )

    def check_step(self, h: float) -> None:
        """The filter brakes within one step and never needs more jerk than a step's worth of
        acceleration change, which holds where V >= 1.5 A h and J >= 2 A / h (the Franka at 10 and
        40 ms); a control step that breaks either is refused with this message."""
        _, _, v, a, j = self.arrays()
        if np.any(v < 1.5 * a * h) or np.any(j < 2.0 * a / h):
            raise ValueError(
                f"a control step of {h} s is too long for these joint limits: the limit filter needs "
                "velocity >= 1.5 x acceleration x step and jerk >= 2 x acceleration / step for every joint"
            )

    def filter_bounds(self, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(low, high, velocity, acceleration) as the filter keeps them: the position range less
        A h² / 3 at each end, room for the forced turn to rest of the last two steps."""
        low, high, v, a, _ = self.arrays()
        margin = a * h * h / 3.0
        return low + margin, high - margin, v, a


def spline_matrices(steps: int, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(S_v, S_a), each (T+1, T+1): the knot velocities and accelerations of the clamped cubic
    spline through y (T+1 points h apart, zero velocity at both ends) are S_v y and S_a y."""
    n = steps + 1
    tri, rhs, diff = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    tri[0, 0] = tri[-1, -1] = 1.0
    for j in range(1, n - 1):
        tri[j, j - 1 : j + 2] = (1.0, 4.0, 1.0)
        rhs[j, j + 1], rhs[j, j - 1] = 3.0 / h, -3.0 / h
    for j in range(n - 1):
        diff[j, j + 1], diff[j, j] = 1.0, -1.0
    sv = np.linalg.solve(tri, rhs)
    sa = np.empty((n, n))
    sa[:-1] = (6.0 / h * diff[:-1] - 4.0 * sv[:-1] - 2.0 * sv[1:]) / h
    sa[-1] = (-6.0 / h * diff[-2] + 2.0 * sv[-2] + 4.0 * sv[-1]) / h
    return sv, sa


def feedback_gains(pole: float = 0.5) -> np.ndarray:
    """Gains on the (position, velocity·h, acceleration·h²) error of one spline step that make the
    error decay with a triple pole at `pole` (Ackermann's formula)."""
    a = np.array([[1.0, 1.0, 1.0 / 3.0], [0.0, 1.0, 0.5], [0.0, 0.0, 0.0]])
    b = np.array([[1.0 / 6.0], [0.5], [1.0]])
    ctrb = np.hstack([b, a @ b, a @ a @ b])
    c = np.poly([pole] * 3)
    phi = a @ a @ a + c[1] * a @ a + c[2] * a + c[3] * np.eye(3)
    return (np.array([[0.0, 0.0, 1.0]]) @ np.linalg.inv(ctrb) @ phi)[0]


GAINS = feedback_gains()
#: Halvings of the position bound's interval: 2 A / 2^24, a few µrad/s² at most.
BISECTIONS = 24


def segment_peak(xp: Any, v: Any, a: Any, a_next: Any, h: float) -> Any:
    """How far (>= 0) a joint goes over one step from velocity v as its acceleration goes
    linearly from a to a_next: the cubic's largest value, at an end or where its velocity is 0."""
    c2 = (a_next - a) / (2.0 * h)

    def x(t: Any) -> Any:
        return v * t + a * t * t / 2.0 + c2 * t * t * t / 3.0

    disc = a * a - 4.0 * c2 * v
    root = xp.sqrt(xp.where(disc > 0.0, disc, 0.0))
    curved = xp.abs(c2) > 1e-12
    c2_safe = xp.where(curved, c2, 1.0)
    a_safe = xp.where(xp.abs(a) > 1e-12, a, 1.0)
    peak = xp.maximum(0.0 * v, x(h + 0.0 * v))
    for s in (1.0, -1.0):
        t = xp.where(curved, (-a + s * root) / (2.0 * c2_safe), -v / a_safe)
        peak = xp.maximum(peak, xp.where(disc >= 0.0, x(xp.clip(t, 0.0, h)), 0.0))
    return peak


def braking_reach(xp: Any, v: Any, a: Any, amax: Any, h: float) -> Any:
    """How far past its position a joint at velocity v and acceleration a still goes when it
    brakes as hard as it may: acceleration ramped to -amax over one step, then held to rest."""
    first = segment_peak(xp, v, a, -amax + 0.0 * a, h)
    v1 = v + h * (a - amax) / 2.0
    end = v * h + h * h * (a / 3.0 - amax / 6.0)
    return xp.maximum(first, end + xp.maximum(v1, 0.0) ** 2 / (2.0 * amax))


def _next(p: Any, v: Any, a: Any, a_next: Any, h: float) -> tuple[Any, Any]:
    """Position and velocity one step on, the acceleration going linearly from a to a_next."""
    return p + v * h + h * h * (a / 3.0 + a_next / 6.0), v + h * (a + a_next) / 2.0


def _repeat(body: Callable[[Any], Any], times: int, init: Any) -> Any:
    for _ in range(times):
        init = body(init)
    return init


@dataclass(frozen=True)
class ArrayOps:
    """What the filter's step needs of an array library: its namespace, a way to keep a value out
    of a gradient, and a loop (JAX: stop_gradient and a lax.fori_loop, which compiles its body once)."""

    xp: Any
    freeze: Callable[[Any], Any] = lambda x: x
    repeat: Callable[[Callable[[Any], Any], int, Any], Any] = _repeat


NUMPY = ArrayOps(np)


def _position_bound(
    ops: ArrayOps, state: tuple[Any, Any, Any], lo: Any, hi: Any, limit: Any, amax: Any, h: float, sign: float
) -> Any:
    """The largest (sign 1) or smallest (sign -1) next acceleration in [lo, hi] from which the
    joint still stops short of `limit`, by bisection (its reach grows with that acceleration);
    the given bound, with its gradient, where that one already stops short."""
    xp, p, v, a = ops.xp, *state

    def safe(a_next: Any) -> Any:
        p1, v1 = _next(p, v, a, a_next, h)
        here = segment_peak(xp, sign * v, sign * a, sign * a_next, h)
        later = sign * (p1 - p) + braking_reach(xp, sign * v1, sign * a_next, amax, h)
        return sign * (p - limit) + xp.maximum(here, later) <= 0.0

    def halve(pair: tuple[Any, Any]) -> tuple[Any, Any]:
        good, bad = pair
        mid = (good + bad) / 2.0
        fine = safe(mid)
        return xp.where(fine, mid, good), xp.where(fine, bad, mid)

    good, bad = (lo, hi) if sign > 0 else (hi, lo)
    given = bad
    free = safe(given)
    if xp is np and np.all(free):
        return given
    good, bad = ops.repeat(halve, BISECTIONS, (good, bad))
    # Where the position limit does not bind, the given bound (the velocity's, the rest's) keeps
    # its gradient; where it binds, the bisection's bound stays out of it.
    return xp.where(free, given, ops.freeze(xp.where(safe(bad), bad, good)))


def filter_step(
    ops: ArrayOps,
    bounds: tuple[Any, Any, Any, Any],
    h: float,
    state: tuple[Any, Any, Any],
    ref: tuple[Any, Any, Any, Any],
    after: Any,
) -> tuple[Any, Any, Any]:
    """One step of the limit filter, from (p, v, a) at a knot to the next knot's.

    `ref` is the reference spline's position, velocity and acceleration at this knot and its
    acceleration at the next; `after` how many steps remain after this one (0: the last, which
    ends at rest); `bounds` as `JointLimits.filter_bounds`. The next knot's acceleration is the
    reference's plus error feedback, clipped to what keeps the acceleration, the velocity
    (also inside the step), the braking for the position limits and the rest at the end possible;
    a joint inside the margin (a start there: a gripper resting fully open) may stay where it
    is; the position bounds' bisection stays out of a gradient."""
    xp, (low, high, vmax, amax) = ops.xp, bounds
    p, v, a = state
    r, rd, rdd, rdd_next = ref
    feedback = GAINS[0] * (p - r) + GAINS[1] * (v - rd) * h + GAINS[2] * (a - rdd) * h * h
    want = rdd_next - feedback / (h * h)
    c = v + h * a / 2.0
    band = xp.maximum(after - 1.0, 0.0) * amax
    lo = xp.maximum(xp.maximum(-(vmax + c) / h, -band - c / h), -amax)
    hi = xp.maximum(xp.minimum(xp.minimum((vmax - c) / h, band - c / h), amax), lo)
    hi = _position_bound(ops, (p, v, a), lo, hi, xp.maximum(high, p), amax, h, 1.0)
    lo = xp.minimum(_position_bound(ops, (p, v, a), lo, hi, xp.minimum(low, p), amax, h, -1.0), hi)
    a_next = xp.where(after > 0, xp.clip(want, lo, hi), 0.0 * want)
    p1, v1 = _next(p, v, a, a_next, h)
    return p1, v1, a_next


def spline_state(actions: np.ndarray, q0: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The motion's knot positions, velocities and accelerations (T+1, m), from q0 at t = 0."""
    y = np.concatenate([np.asarray(q0, float)[None], np.asarray(actions, float)], axis=0)
    sv, sa = spline_matrices(len(y) - 1, h)
    return y, sv @ y, sa @ y


def limit_actions(actions: np.ndarray, q0: np.ndarray, limits: JointLimits, h: float) -> np.ndarray:
    """`actions` (T, m) as the limit filter makes them: a sequence whose motion is inside `limits`."""
    limits.check_step(h)
    bounds = limits.filter_bounds(h)
    y, yd, ydd = spline_state(actions, q0, h)
    steps = len(y) - 1
    state = (y[0], np.zeros_like(y[0]), np.zeros_like(y[0]))
    out = np.empty_like(y[1:])
    for j in range(steps):
        state = filter_step(NUMPY, bounds, h, state, (y[j], yd[j], ydd[j], ydd[j + 1]), float(steps - 1 - j))
        out[j] = state[0]
    return out


def limit_ratios(actions: np.ndarray, q0: np.ndarray, limits: JointLimits, h: float) -> dict[str, float]:
    """The motion's largest ratio to each limit over all joints and all of it (1: at the limit):
    position (its distance from the middle of the range over half the range), velocity,
    acceleration and jerk."""
    low, high, vmax, amax, jmax = limits.arrays()
    y, yd, ydd = spline_state(actions, q0, h)
    v0, a0 = yd[:-1], ydd[:-1]
    jerk = (ydd[1:] - a0) / h
    curved = np.abs(jerk) > 1e-12
    t_turn = np.clip(np.where(curved, -a0 / np.where(curved, jerk, 1.0), 0.0), 0.0, h)
    speed = np.maximum(np.abs(yd).max(axis=0), np.abs(v0 + a0 * t_turn + jerk * t_turn**2 / 2.0).max(axis=0))
    up = y[:-1] + segment_peak(np, v0, a0, ydd[1:], h)
    down = y[:-1] - segment_peak(np, -v0, -a0, -ydd[1:], h)
    mid, half = (high + low) / 2.0, (high - low) / 2.0
    reach = np.maximum(np.abs(up - mid), np.abs(down - mid)).max(axis=0)
    return {
        "position": float(np.max(reach / half)),
        "velocity": float(np.max(speed / vmax)),
        "acceleration": float(np.max(np.abs(ydd).max(axis=0) / amax)),
        "jerk": float(np.max(np.abs(jerk).max(axis=0) / jmax)),
    }


def joint_trajectory(actions: ActionRecord, joint_names: list[str] | None = None) -> TrajectoryRecord:
    """An action record as a JointTrajectory carries it: one point per control step with its
    targets and the velocities and accelerations of the motion they stand for, under the robot's
    `joint_names` (default the model's); a joint_trajectory_controller's splines through them
    run exactly that motion."""
    _, velocity, acceleration = spline_state(actions.actuator_targets, actions.initial_qpos, actions.control_dt)
    return TrajectoryRecord.of_actions(actions, joint_names, velocity[1:], acceleration[1:])
