"""A scripted motion timed for the robot: same path, inside the limits, never faster than its script."""

from __future__ import annotations

import numpy as np
import pytest

from ros_difftransfer.engine.timing import retime
from ros_difftransfer.tasks.limits import limit_ratios
from ros_difftransfer.tasks.robots import PANDA_ARM

Q0 = np.array(PANDA_ARM.home)
LIMITS, H = PANDA_ARM.limits, 0.01
MOVE = np.array([0.8, -0.4, 0.6, 0.5, -0.7, 0.3, 1.0])


def _script(steps: int, moving: int) -> np.ndarray:
    """A straight move by MOVE over `moving` control steps, then a hold, `steps` in all."""
    share = np.minimum(np.arange(1, steps + 1) / moving, 1.0)
    return Q0 + share[:, None] * MOVE


def test_a_script_too_fast_for_the_arm_keeps_its_path_and_ends_where_it_ends() -> None:
    """1 rad in 0.1 s is 10 rad/s: retimed, the motion keeps every limit, stays on the straight
    path and reaches the script's end."""
    script = _script(200, 10)
    assert limit_ratios(script, Q0, LIMITS, H)["velocity"] > 3
    timed = retime(script, Q0, LIMITS, H, 200)
    assert max(limit_ratios(timed, Q0, LIMITS, H).values()) <= 1.0 + 1e-9
    np.testing.assert_allclose(timed[-1], Q0 + MOVE, atol=1e-6)
    share = (timed - Q0) @ MOVE / (MOVE @ MOVE)
    np.testing.assert_allclose(timed, Q0 + share[:, None] * MOVE, atol=2e-3)
    moving = int(np.nonzero(np.abs(np.diff(timed, axis=0)).max(axis=1) > 1e-6)[0][-1]) + 1
    assert 20 < moving < 150


def test_a_script_the_arm_can_follow_keeps_its_pace() -> None:
    """A move slow enough for the arm (0.25 of it per second) comes out no faster than scripted."""
    scripted = 0.5 - 0.5 * np.cos(np.pi * np.minimum(np.arange(1, 421) / 400, 1.0))
    timed = retime(Q0 + scripted[:400, None] * 0.3 * MOVE, Q0, LIMITS, H, 420)
    share = (timed - Q0) @ MOVE / (0.3 * MOVE @ MOVE)
    assert np.all(share <= scripted + 0.02)
    assert share[399] > 0.9


def test_a_motion_that_needs_more_time_than_the_task_has_is_refused_with_the_time_it_needs() -> None:
    with pytest.raises(ValueError, match=r"needs \d+\.\d+ s within the robot's limits, more than the task's 30 steps"):
        retime(_script(30, 10), Q0, LIMITS, H, 30)
