"""Independent check: replay an action sequence in the C MuJoCo engine (no JAX).

Same MJCF (a shape task's at its target shape σ, compiled exactly: :mod:`.shape`), the object's
base body moved by Δs, `mujoco.mj_step` per control step, the actions
run as the robot's controller runs them (through its limit filter, :mod:`.controller`). This is
the engine that users run, so a transfer's success is reported from here.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np

from ros_difftransfer.engine.controller import executed
from ros_difftransfer.engine.scene import initial_qpos, move_base, scene_info
from ros_difftransfer.engine.shape import model_at
from ros_difftransfer.tasks import Task


@dataclass(frozen=True)
class Replay:
    """A C-engine replay: the object joint and robot joints per control step, the verdict, and
    the actions as the controller ran them."""

    object_joint: np.ndarray  # (T,) rad or m
    robot_qpos: np.ndarray  # (T, m)
    robot_qvel: np.ndarray  # (T, m)
    distance: float  # task unit
    success: bool
    actions: np.ndarray  # (T, m): the actions as the controller ran them (`controller.executed`)
    qpos: np.ndarray | None = None  # (T, nq): the whole scene's joints, for drawing it (render, bag markers)


def replay(
    task: Task,
    actions: np.ndarray,
    delta: np.ndarray,
    robot_q0: np.ndarray | None = None,
    robot_qd0: np.ndarray | None = None,
    solver_iterations: int | None = None,
    *,
    model: mujoco.MjModel | None = None,
    substeps: int | None = None,
) -> Replay:
    """Replay `actions` (T, m) at the task point `delta` (Δs, then a shape task's σ) in C MuJoCo
    as the controller runs them, each held for the
    task's substeps; `solver_iterations` overrides the scene's. `model` (a copy of the task's
    scene, e.g. a perturbed one, :mod:`.perturb`; left as it is) and `substeps` stand in for the
    task's own."""
    return replay_executed(
        task,
        executed(task, actions, robot_q0),
        delta,
        robot_q0,
        robot_qd0,
        solver_iterations,
        model=model,
        substeps=substeps,
    )


def replay_executed(
    task: Task,
    actions: np.ndarray,
    delta: np.ndarray,
    robot_q0: np.ndarray | None = None,
    robot_qd0: np.ndarray | None = None,
    solver_iterations: int | None = None,
    *,
    model: mujoco.MjModel | None = None,
    substeps: int | None = None,
) -> Replay:
    """`replay` of actions already as the controller runs them (`controller.executed`), for a
    caller that replays one sequence more than once."""
    actions = np.asarray(actions, float)
    m = model_at(task, delta) if model is None else copy.copy(model)
    info = scene_info(task, m)
    if solver_iterations is not None:
        m.opt.iterations = int(solver_iterations)
    move_base(m, info.base_body, info.base_pos0, info.base_quat0, np.asarray(delta, float))
    d = mujoco.MjData(m)
    d.qpos[:] = initial_qpos(task, m, info, robot_q0)
    if robot_qd0 is not None:
        d.qvel[info.arm_dof] = robot_qd0
    d.ctrl[:] = d.qpos[info.arm_qpos]
    mujoco.mj_forward(m, d)
    obj = np.empty(len(actions))
    qr = np.empty_like(actions)
    qv = np.empty_like(actions)
    qpos = np.empty((len(actions), m.nq))
    for t, a in enumerate(actions):
        d.ctrl[:] = a
        mujoco.mj_step(m, d, nstep=task.substeps if substeps is None else substeps)
        qpos[t] = d.qpos
        obj[t] = d.qpos[info.object_qpos]
        qr[t] = d.qpos[info.arm_qpos]
        qv[t] = d.qvel[info.arm_dof]
    return Replay(obj, qr, qv, task.distance(obj[-1]), task.succeeded(obj[-1]), actions, qpos)
