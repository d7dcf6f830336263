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
