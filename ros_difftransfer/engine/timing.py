"""A scripted motion timed for the robot: the same path, as fast as the script where the robot's
limits allow and slower where they do not.

A demonstration's script (IK through waypoints or along a grasp, at the task file's steps) says
where the joints go and roughly when; its timing need not be one a real arm can follow. `retime`
keeps the path and finds the fastest timing along it that never outruns the script and keeps the
joints' velocities and accelerations inside 90% of their limits (time-optimal path
parameterisation: the velocity ceiling of the limits, then a forward pass at the largest
acceleration and a backward pass at the largest deceleration), then samples it at the control
steps and runs it through the limit filter at 95% of the limits, so that the robot's own
filter leaves a demonstration as it is.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from ros_difftransfer.tasks.limits import JointLimits, limit_actions

#: The share of each velocity and acceleration limit the timing plans with.
PLAN_SHARE = 0.9
#: The share of the limits the limit filter keeps the sampled motion to (the spline through the
#: control steps may overshoot the plan where the path turns sharply): room for a transfer to
#: adapt, and a demonstration the robot's own filter leaves as it is, away from its clipping
#: (where a gradient is one-sided).
FINAL_SHARE = 0.95
#: Points of the path's grid the timing is worked out on.
GRID = 2000


def _accelerations(d1: np.ndarray, d2: np.ndarray, u: np.ndarray, amax: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per grid point at squared path speed u: the path accelerations [lo, hi] with every joint's
    |q' s'' + q'' u| <= amax, and whether there is one."""
    still = np.abs(d1) < 1e-9
    c = np.where(still, 1.0, d1)
    a, b = (-amax - d2 * u[:, None]) / c, (amax - d2 * u[:, None]) / c
    lo = np.where(still, -np.inf, np.minimum(a, b)).max(axis=1)
    hi = np.where(still, np.inf, np.maximum(a, b)).min(axis=1)
    ok = (lo <= hi) & np.all(~still | (np.abs(d2 * u[:, None]) <= amax), axis=1)
    return lo, hi, ok


def _ceiling(d1: np.ndarray, d2: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> np.ndarray:
    """The largest squared path speed at each grid point that the velocity limits and some path
    acceleration within the acceleration limits allow (bisection)."""
    with np.errstate(divide="ignore"):
        top = np.min(np.where(np.abs(d1) > 1e-12, (vmax / np.abs(d1)) ** 2, np.inf), axis=1)
    top = np.minimum(top, 1e6)
    low, high = np.zeros_like(top), top.copy()
    for _ in range(60):
        mid = (low + high) / 2.0
        ok = _accelerations(d1, d2, mid, amax)[2]
        low, high = np.where(ok, mid, low), np.where(ok, high, mid)
    return np.where(_accelerations(d1, d2, top, amax)[2], top, low)


def retime(script: np.ndarray, q0: np.ndarray, limits: JointLimits, h: float, steps: int) -> np.ndarray:
    """`script` (T_s, m: the joints at each control step of the script, from rest at q0) along the
    same path, timed for the robot and sampled at `steps` control steps of h s, holding the end.

    ValueError, naming the time the motion needs, when it does not fit in steps x h."""
    q = np.vstack([np.asarray(q0, float)[None], np.asarray(script, float)])
    _, _, vmax, amax, _ = limits.arrays()
    vmax, amax = PLAN_SHARE * vmax, PLAN_SHARE * amax
    travel = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0) / vmax, axis=1))])
    if travel[-1] < 1e-9:
        return limit_actions(np.tile(q[-1], (steps, 1)), q0, limits, h)
    keep = [0]
    for i in range(1, len(q)):
        if travel[i] - travel[keep[-1]] > 1e-3 * travel[-1]:
            keep.append(i)
    end = int(np.argmax(travel >= travel[-1]))
    if travel[end] > travel[keep[-1]]:
        keep.append(end)
    knots = travel[keep] / travel[-1]
    path = CubicSpline(knots, q[keep], bc_type="natural")
    s = np.linspace(0.0, 1.0, GRID)
    ds = s[1] - s[0]
    d1, d2 = path(s, 1), path(s, 2)
    script_speed = np.interp(s, knots, np.gradient(knots, np.asarray(keep, float) * h))
    ceiling = np.minimum(_ceiling(d1, d2, vmax, amax), np.maximum(script_speed, 1e-3) ** 2)
    u = np.zeros(GRID)
    for i in range(GRID - 1):
        hi = _accelerations(d1[i : i + 1], d2[i : i + 1], u[i : i + 1], amax)[1][0]
        u[i + 1] = min(ceiling[i + 1], u[i] + 2.0 * max(hi, 0.0) * ds)
    u[-1] = 0.0
    for i in range(GRID - 1, 0, -1):
        lo = _accelerations(d1[i : i + 1], d2[i : i + 1], u[i : i + 1], amax)[0][0]
        u[i - 1] = min(u[i - 1], u[i] + 2.0 * max(-lo, 0.0) * ds)
    speed = np.sqrt(np.maximum(u, 0.0))
    t = np.concatenate([[0.0], np.cumsum(2.0 * ds / np.maximum(speed[1:] + speed[:-1], 1e-12))])
    if t[-1] > steps * h:
        raise ValueError(
            f"the demonstration's motion needs {t[-1]:.2f} s within the robot's limits, more than the "
            f"task's {steps} steps of {h} s ({steps * h:.2f} s): give the task more steps"
        )
    at = np.interp(h * np.arange(1, steps + 1), t, s)
    inside = limit_actions(path(at), q0, limits.share(FINAL_SHARE), h)
    return limit_actions(inside, q0, limits, h)  # the robot's own position margins
