"""What the robot's controller runs of an action sequence, and how near its limits that is.

Every engine here (the C replay, the benchmark's judge, the MJX simulator) runs an action
sequence as a controller would: through the robot's limit filter (:mod:`ros_difftransfer.tasks.limits`),
which leaves a sequence inside the limits as it is. Results hold filtered sequences, so what a
bag or a JointTrajectory carries is what was simulated and judged.
"""

from __future__ import annotations

import numpy as np

from ros_difftransfer.engine.scene import control_dt
from ros_difftransfer.tasks import Task
from ros_difftransfer.tasks.limits import limit_actions, limit_ratios

#: How far past a limit a ratio may read and still pass: the float rounding of a motion the
#: filter put exactly at a limit.
RATIO_TOLERANCE = 1e-6


def start_posture(task: Task, robot_q0: np.ndarray | None = None) -> np.ndarray:
    """The robot's joints at t = 0: `robot_q0`, else the task's home."""
    return np.asarray(task.home if robot_q0 is None else robot_q0, float)


def executed(task: Task, actions: np.ndarray, robot_q0: np.ndarray | None = None) -> np.ndarray:
    """`actions` (T, m) as the robot's controller runs them: through its limit filter. A caller
    that replays or judges one sequence more than once filters it here once and hands the result
    to `replay.replay_executed` / `judge.judge_in` (the filter costs most of a replay)."""
    actions = np.asarray(actions, float)
    if actions.ndim != 2 or actions.shape[1] != len(task.robot.joints):
        raise ValueError(f"actions must be T x {len(task.robot.joints)}, got shape {actions.shape}")
    return limit_actions(actions, start_posture(task, robot_q0), task.robot.limits, control_dt(task))


def limit_report(
    task: Task,
    actions: np.ndarray,
    robot_q0: np.ndarray | None = None,
    robot_qvel: np.ndarray | None = None,
) -> dict[str, float]:
    """The largest ratio to each of the robot's limits (1: at it) of the motion `actions` stand
    for (position, velocity, acceleration, jerk), and, given a replay's joint velocities per
    control step, of the simulated arm's velocity and its acceleration between control steps
    (`arm_*`, the arm's joints) and of the gripper's fingers (`finger_*`, a robot with fingers:
    what contacts push them, apart, since the arm's joints are what a controller's limits stop)."""
    h = control_dt(task)
    out = limit_ratios(actions, start_posture(task, robot_q0), task.robot.limits, h)
    if robot_qvel is not None:
        _, _, vmax, amax, _ = task.robot.limits.arrays()
        qv = np.concatenate([np.zeros((1, len(vmax))), np.asarray(robot_qvel, float)])
        v, a = np.abs(qv) / vmax, np.abs(np.diff(qv, axis=0)) / h / amax
        arm = task.robot.arm
        out["arm_velocity"] = float(np.max(v[:, arm]))
        out["arm_acceleration"] = float(np.max(a[:, arm]))
        if task.robot.fingers:
            out["finger_velocity"] = float(np.max(v[:, arm.stop :]))
            out["finger_acceleration"] = float(np.max(a[:, arm.stop :]))
    return out


def within_limits(report: dict[str, float]) -> bool:
    """Whether a `limit_report` of the commanded motion is inside every limit."""
    return all(report[k] <= 1.0 + RATIO_TOLERANCE for k in ("position", "velocity", "acceleration", "jerk"))
