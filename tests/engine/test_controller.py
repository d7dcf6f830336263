"""What the controller runs: each task's robot limits fit its model, the filter and the limit report."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from ros_difftransfer.engine.controller import executed, limit_report, start_posture, within_limits
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.engine.scene import control_dt, load_model
from ros_difftransfer.tasks import BUILTIN_TASKS, get_task


@pytest.mark.parametrize("name", BUILTIN_TASKS)
def test_each_robot_limit_lies_within_its_model_and_the_start_within_it(name: str) -> None:
    """The declared position limits are inside the joint ranges the simulation enforces, and the
    task starts inside them, so a sequence inside the limits is one the model can follow."""
    task = get_task(name)
    m = load_model(task)
    lim = task.robot.limits
    for j, joint in enumerate(task.robot.joints):
        low, high = m.jnt_range[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, joint)]
        assert low - 1e-9 <= lim.low[j] < lim.high[j] <= high + 1e-9, joint
    assert np.all(start_posture(task) >= np.array(lim.low)) and np.all(start_posture(task) <= np.array(lim.high))
    lim.check_step(control_dt(task))


def test_a_sequence_past_the_limits_is_reported_so_and_its_filtered_form_is_within() -> None:
    task = get_task("kitchen_slide_cabinet")
    rng = np.random.default_rng(0)
    raw = start_posture(task) + np.cumsum(rng.normal(0.0, 0.1, (task.steps, len(task.robot.joints))), axis=0)
    raw = np.clip(raw, task.robot.limits.low, task.robot.limits.high)
    assert not within_limits(limit_report(task, raw))
    fine = executed(task, raw)
    report = limit_report(task, fine, robot_qvel=replay(task, fine, np.zeros(6)).robot_qvel)
    assert within_limits(report)
    assert {"arm_velocity", "arm_acceleration"} <= set(report) and report["arm_velocity"] > 0


def test_the_simulated_fingers_are_reported_apart_from_the_arm() -> None:
    """A contact that pushes a finger open at 4x its speed limit is the finger's ratio, not the
    arm's; the paper scenes' arm has no fingers and reports none."""
    task = get_task("kitchen_knob")
    actions = np.tile(start_posture(task), (task.steps, 1))
    qvel = np.zeros_like(actions)
    qvel[10, 8] = 4 * task.robot.limits.velocity[8]
    qvel[20, 2] = 0.5 * task.robot.limits.velocity[2]
    report = limit_report(task, actions, robot_qvel=qvel)
    assert report["finger_velocity"] == pytest.approx(4.0) and report["arm_velocity"] == pytest.approx(0.5)
    assert "finger_velocity" not in limit_report(get_task("open_door"), actions[:, :7], robot_qvel=qvel[:, :7])


def test_a_replay_runs_what_the_controller_runs_and_says_so() -> None:
    """`replay` filters once and keeps what it ran (`Replay.actions`, what a result hands on);
    `replay_executed` runs a sequence as it is given, so a caller that filtered it once replays
    the same motion."""
    from ros_difftransfer.engine.replay import replay_executed

    task = get_task("close_grill")
    raw = start_posture(task) + np.linspace(0.0, 0.6, task.steps)[:, None] * np.ones(len(task.robot.joints))
    fine = executed(task, raw)
    assert not np.allclose(fine, raw)  # the raw ramp is past the limits: the filter changes it
    rep = replay(task, raw, np.zeros(6))
    np.testing.assert_array_equal(rep.actions, fine)
    again = replay_executed(task, fine, np.zeros(6))
    np.testing.assert_array_equal(again.actions, fine)
    np.testing.assert_array_equal(again.robot_qpos, rep.robot_qpos)
    unfiltered = replay_executed(task, raw, np.zeros(6))
    assert not np.allclose(unfiltered.robot_qpos, rep.robot_qpos)
    with pytest.raises(ValueError, match="actions must be T x 7"):
        executed(task, raw[:, :3])
