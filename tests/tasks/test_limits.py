"""The robot's limits and the limit filter: any sequence comes out inside them, one inside stays."""

from __future__ import annotations

import numpy as np
import pytest

from ros_difftransfer.bags import ActionRecord
from ros_difftransfer.tasks.limits import JointLimits, joint_trajectory, limit_actions, limit_ratios, spline_state
from ros_difftransfer.tasks.robots import FRANKA_KITCHEN, PANDA_ARM, Robot

KITCHEN_HOME = np.array([0.625, 0.659, 0.472, -1.625, -1.002, 0.854, 1.371, 0.04, 0.04])
#: (robot, start, control step, steps): the paper scenes' arm and the kitchen's Franka.
CASES = [(PANDA_ARM, np.array(PANDA_ARM.home), 0.01, 150), (FRANKA_KITCHEN, KITCHEN_HOME, 0.04, 60)]
IDS = ["panda_arm", "franka_kitchen"]


def sequences(robot: Robot, q0: np.ndarray, steps: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Sequences far outside the limits: noise, random walks, fast ramps, jumps to the range's ends."""
    low, high = np.array(robot.limits.low), np.array(robot.limits.high)
    m, scale = len(q0), robot.scale
    out = []
    for _ in range(6):
        out.append(q0 + rng.normal(0.0, 1.0, (steps, m)) * scale)
        out.append(q0 + np.cumsum(rng.normal(0.0, 0.05, (steps, m)), axis=0) * scale)
        out.append(q0 + np.linspace(0.0, 1.0, steps)[:, None] * rng.normal(0.0, 1.5, m) * scale)
        out.append(np.where(rng.random(m) < 0.5, low, high) + np.zeros((steps, m)))
    return [np.clip(x, low, high) for x in out]


@pytest.mark.parametrize(("robot", "q0", "h", "steps"), CASES, ids=IDS)
def test_any_sequence_comes_out_inside_every_limit(robot: Robot, q0: np.ndarray, h: float, steps: int) -> None:
    rng = np.random.default_rng(3)
    raw_worst = 0.0
    for x in sequences(robot, q0, steps, rng):
        raw_worst = max(raw_worst, limit_ratios(x, q0, robot.limits, h)["acceleration"])
        ratios = limit_ratios(limit_actions(x, q0, robot.limits, h), q0, robot.limits, h)
        assert max(ratios.values()) <= 1.0 + 1e-9, ratios
    assert raw_worst > 2.0  # the inputs really were outside


@pytest.mark.parametrize(("robot", "q0", "h", "steps"), CASES, ids=IDS)
def test_a_filtered_sequence_is_left_as_it_is_and_ends_at_rest(
    robot: Robot, q0: np.ndarray, h: float, steps: int
) -> None:
    for x in sequences(robot, q0, steps, np.random.default_rng(4))[:8]:
        once = limit_actions(x, q0, robot.limits, h)
        np.testing.assert_allclose(limit_actions(once, q0, robot.limits, h), once, atol=1e-8)
        _, velocity, acceleration = spline_state(once, q0, h)
        np.testing.assert_allclose(velocity[-1], 0.0, atol=1e-9)
        np.testing.assert_allclose(acceleration[-1], 0.0, atol=1e-6)


@pytest.mark.parametrize(("robot", "q0", "h", "steps"), CASES, ids=IDS)
def test_a_slow_smooth_motion_is_barely_changed(robot: Robot, q0: np.ndarray, h: float, steps: int) -> None:
    """A minimum-jerk move of 0.3 rad (a finger: closing by 3 mm) over the whole sequence is far
    inside the limits; the filter changes it by little more than its fingers' start margin."""
    tau = np.arange(1, steps + 1) / steps
    move = np.where(robot.scale < 1, -0.003, 0.3)
    x = q0 + (10 * tau**3 - 15 * tau**4 + 6 * tau**5)[:, None] * move
    ratios = limit_ratios(x, q0, robot.limits, h)
    assert max(ratios["velocity"], ratios["acceleration"], ratios["jerk"]) < 0.25
    np.testing.assert_allclose(limit_actions(x, q0, robot.limits, h), x, atol=5e-4)


def test_a_joint_resting_at_its_limit_stays_there() -> None:
    """The kitchen's fingers start fully open, at their 4 cm limit, and may stay so."""
    hold = np.tile(KITCHEN_HOME, (60, 1))
    np.testing.assert_allclose(limit_actions(hold, KITCHEN_HOME, FRANKA_KITCHEN.limits, 0.04), hold, atol=1e-12)


def test_the_ratios_measure_what_breaks_the_limits() -> None:
    """A ramp at twice joint 1's speed limit is 2x, nearly at once; a jump of 0.1 rad in 10 ms is far past
    the acceleration limit; a posture past a joint's range is past its position limit."""
    q0, h, lim = np.array(PANDA_ARM.home), 0.01, PANDA_ARM.limits
    ramp = np.tile(q0, (150, 1))
    ramp[:, 0] += 2 * 2.175 * h * np.arange(1, 151)
    assert limit_ratios(ramp, q0, lim, h)["velocity"] >= 2.0
    jump = np.tile(q0, (150, 1))
    jump[75:, 1] += 0.1
    assert limit_ratios(jump, q0, lim, h)["acceleration"] > 10
    far = np.tile(q0, (150, 1))
    far[:, 3] = -0.01
    assert limit_ratios(far, q0, lim, h)["position"] > 1.0
    assert max(limit_ratios(np.tile(q0, (150, 1)), q0, lim, h).values()) < 1.0


def test_the_spline_is_exact_for_a_cubic_at_rest_at_both_ends() -> None:
    t = np.arange(0, 11) * 0.1
    y = (t**2 * (3 - 2 * t))[:, None]
    positions, velocity, acceleration = spline_state(y[1:], y[0], 0.1)
    np.testing.assert_allclose(velocity[:, 0], 6 * t * (1 - t), atol=1e-12)
    np.testing.assert_allclose(acceleration[:, 0], 6 - 12 * t, atol=1e-10)


def test_limits_that_cannot_be_kept_are_refused_with_the_reason() -> None:
    with pytest.raises(ValueError, match="one value per joint"):
        JointLimits((0.0,), (1.0, 1.0), (1.0,), (1.0,), (1.0,))
    with pytest.raises(ValueError, match="low < high"):
        JointLimits((1.0,), (0.0,), (1.0,), (1.0,), (1.0,))
    with pytest.raises(ValueError, match="too long for these joint limits"):
        PANDA_ARM.limits.check_step(1.0)
    with pytest.raises(ValueError, match="7 joints but limits for 1"):
        Robot("arm", PANDA_ARM.joints, PANDA_ARM.home, "tip", JointLimits((0.0,), (1.0,), (1.0,), (1.0,), (1.0,)))


def test_a_joint_trajectory_carries_the_motions_velocities_and_accelerations() -> None:
    q0, h = np.array(PANDA_ARM.home), 0.01
    targets = limit_actions(q0 + np.linspace(0.0, 0.4, 150)[:, None] * np.ones(7), q0, PANDA_ARM.limits, h)
    record = ActionRecord(
        task="t",
        scene_file="s.xml",
        scene_sha256="0" * 64,
        delta=np.zeros(6),
        control_dt=h,
        joint_names=list(PANDA_ARM.joints),
        actuator_targets=targets,
        initial_qpos=q0,
        initial_qvel=np.zeros(7),
    )
    trajectory = joint_trajectory(record, [f"fr3_joint{i}" for i in range(1, 8)])
    _, velocity, acceleration = spline_state(targets, q0, h)
    np.testing.assert_allclose(trajectory.velocities, velocity[1:])
    np.testing.assert_allclose(trajectory.accelerations, acceleration[1:])
    np.testing.assert_allclose(trajectory.times, h * np.arange(1, 151))
    assert trajectory.joint_names[0] == "fr3_joint1" and np.abs(trajectory.velocities).max() > 0.1


def test_a_share_of_the_limits_scales_velocity_and_acceleration_only() -> None:
    lim = PANDA_ARM.limits
    part = lim.share(0.95)
    np.testing.assert_allclose(part.velocity, 0.95 * np.asarray(lim.velocity))
    np.testing.assert_allclose(part.acceleration, 0.95 * np.asarray(lim.acceleration))
    assert (part.low, part.high, part.jerk) == (lim.low, lim.high, lim.jerk)
    for bad in (0.0, 1.5):
        with pytest.raises(ValueError, match="share of the joint limits"):
            lim.share(bad)
