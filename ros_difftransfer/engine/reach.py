"""How far a kitchen task's bounds may go: the robot must reach the handle at every corner of Δs's box."""

from __future__ import annotations

from typing import Any

import numpy as np

from ros_difftransfer.engine.demos import grasp_plan
from ros_difftransfer.engine.ready import approach_problem, clearance_model, touching
from ros_difftransfer.tasks import Task


def reach_problem(task: Task, delta: np.ndarray) -> str:
    """Why the robot cannot reach the task's handle at Δs ('' when it can): in the scene with
    every collision geom (`ready.clearance_model`) its start posture and its straight move to
    the ready posture must touch nothing (`ready.approach_problem`), and the demonstration's IK
    must put the gripper within 3 mm of its grasp schedule until the fingers have closed on the
    handle (`demos.grasp_ik`).
    Whether the rest of the motion can be done is the transfer's question."""
    if task.grasp is None:
        raise ValueError(f"task {task.name} has no grasp: the reach check is a grasp's")
    hit = touching(task, clearance_model(task, delta), task.home)
    if hit:
        return f"the start posture touches {hit[1]} with {hit[0]}"
    _, err, q_ready, ready_err = grasp_plan(task, delta, task.grasp.close)
    if task.grasp.ready_step:
        if ready_err > 3e-3:
            return f"the ready posture misses its pose by {1000 * ready_err:.0f} mm"
        problem = approach_problem(task, delta, q_ready)
        if problem:
            return problem
    return f"the gripper misses the handle by {1000 * err:.0f} mm" if err > 3e-3 else ""


#: The box a kitchen task's bounds are a multiple of: a wheeled base's docking error, 5 cm in x
#: and y and 10° in yaw (z, roll and pitch stay 0 on a flat floor).
REACH_HALF = np.array([0.05, 0.05, 0.0, 0.0, 0.0, np.radians(10)])


REACH_FACTORS = (2.0, 1.6, 1.4, 1.2, 1.0, 0.8, 0.6, 0.4)


def corners(low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """The corners (at most 64, 6) of a box of Δs, each once (a flat side gives fewer)."""
    return np.unique([[high[k] if (i >> k) & 1 else low[k] for k in range(6)] for i in range(64)], axis=0)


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
