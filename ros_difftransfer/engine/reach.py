"""How far a kitchen task's bounds may go: the robot must reach the handle at every corner of Δs's box."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from ros_difftransfer.engine.demos import grasp_ik
from ros_difftransfer.engine.judge import benchmark_model
from ros_difftransfer.tasks import Task


def reach_problem(task: Task, delta: np.ndarray) -> str:
    """Why the robot cannot reach the task's handle at Δs ('' when it can): its start posture
    must touch nothing in the benchmark's full model, and the demonstration's IK must put the
    gripper within 3 mm of its grasp schedule until the fingers have closed on the handle
    (`demos.grasp_ik`). Whether the rest of the motion can be done is the transfer's question."""
    m = benchmark_model(task, delta)
    d = mujoco.MjData(m)
    d.qpos[[m.joint(j).qposadr[0] for j in task.robot.joints]] = task.home
    mujoco.mj_forward(m, d)
    robot = {b for b in range(m.nbody) if m.body(b).name.startswith("panda0_")}
    for c in d.contact[: d.ncon]:
        bodies = {int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])}
        if bodies & robot and c.dist < 0:
            names = sorted(m.body(b).name for b in bodies)
            return f"the start posture touches {names[0]} and {names[1]}"
    _, err = grasp_ik(task, delta, task.grasp.close if task.grasp else None)
    return f"the gripper misses the handle by {1000 * err:.0f} mm" if err > 3e-3 else ""


#: The box a kitchen task's bounds are a fraction of: 5 cm, 5 cm, 3 cm, 5°, 5°, 10°.
REACH_HALF = np.array([0.05, 0.05, 0.03, np.radians(5), np.radians(5), np.radians(10)])


REACH_FACTORS = (1.0, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1)


def corners(low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """The 64 corners (64, 6) of a box of Δs."""
    return np.array([[high[k] if (i >> k) & 1 else low[k] for k in range(6)] for i in range(64)])


def reach_bounds(
    task: Task, half: np.ndarray = REACH_HALF, factors: tuple[float, ...] = REACH_FACTORS, report: Any = None
) -> float:
    """The largest of `factors` f for which the robot can reach the handle (`reach_problem`) at
    Δs = 0 and every corner of the box ±f·half: how the kitchen tasks' bounds were chosen (0 if
    none). `report(f, corner, problem)` sees each corner that fails."""
    if reach_problem(task, np.zeros(6)):
        return 0.0
    for f in factors:
        failed = False
        for c in corners(-f * half, f * half):
            problem = reach_problem(task, c)
            if problem:
                failed = True
                if report is None:
                    break
                report(f, c, problem)
        if not failed:
            return f
    return 0.0
