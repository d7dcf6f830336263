"""A grasp task's ready posture, and whether the straight move to it from the start touches anything.

The ready posture holds the gripper `standoff` back from its grasp; a demonstration moves to it
from the robot's start posture (the benchmark's own) in a straight line in joint space
(`demos.ready_path`). `approach_problem` checks that line against every collision geom of the
kitchen as the scene's own build draws it (`clearance_model`), where the scene's contact pairs
would miss a kettle the arm sweeps through on the way. It is a static check of the geometry at
rest, what a robot's map of the kitchen holds; the benchmark's unmodified model stands for the
real world, and only the judge reads it.
"""

from __future__ import annotations

import copy
import functools
from dataclasses import replace

import mujoco
import numpy as np

from ros_difftransfer.engine.demos import grasp_frame, ready_at, ready_path
from ros_difftransfer.engine.ik import solve_pose_ik
from ros_difftransfer.engine.kitchen_scene import build_spec
from ros_difftransfer.engine.scene import initial_qpos, load_model, move_base, per_task, scene_info
from ros_difftransfer.tasks import Task

#: Postures checked along the move to the ready posture.
APPROACH_SAMPLES = 40


@per_task
@functools.cache
def _clearance_model(task: Task) -> mujoco.MjModel:
    return build_spec(task, visual=True, hand_meshes=True, every_contact=True).compile()


def clearance_model(task: Task, delta: np.ndarray) -> mujoco.MjModel:
    """The kitchen task's scene with every collision geom (the hand's meshes, the elements'
    own shapes; compiled once per task), its robot's mount moved by Δs: what the start, the
    approach and the reach are checked against."""
    m = copy.copy(_clearance_model(task))
    b = m.body(task.base_body).id
    move_base(m, b, np.array(m.body_pos[b]), np.array(m.body_quat[b]), np.asarray(delta, float))
    return m


def touching(task: Task, m: mujoco.MjModel, q: np.ndarray) -> tuple[str, str] | None:
    """The robot body and the other body it penetrates in `m` (a `clearance_model`) at the
    robot's joints `q`, or None."""
    d = mujoco.MjData(m)
    d.qpos[[m.joint(j).qposadr[0] for j in task.robot.joints]] = q
    mujoco.mj_forward(m, d)
    for c in d.contact[: d.ncon]:
        one, two = (m.body(int(m.geom_bodyid[g])).name for g in (c.geom1, c.geom2))
        if c.dist < 0 and one.startswith("panda0_") != two.startswith("panda0_"):
            return (one, two) if one.startswith("panda0_") else (two, one)
    return None


def approach_problem(task: Task, delta: np.ndarray, q_ready: np.ndarray) -> str:
    """Why the straight move from the start posture to `q_ready` at Δs cannot be run ('' when
    it can): the robot must touch nothing of the `clearance_model` along it, start included."""
    m = clearance_model(task, delta)
    for q in [task.home, *ready_path(task, q_ready, APPROACH_SAMPLES)]:
        hit = touching(task, m, q)
        if hit:
            return f"the move to the ready posture strikes {hit[1]} with {hit[0]}"
    return ""


def ready_posture(
    task: Task, candidates: int = 60, seed: int = 0, margin: float = 0.3, deltas: np.ndarray | None = None
) -> tuple[np.ndarray, float]:
    """A ready posture for a grasp task (what its task file's `grasp.ready` holds, the arm's
    seven joints): the gripper `standoff` back from its grasp at Δs = 0, in the arm
    configuration (of IK solutions from `candidates` seeded random starts) that keeps `margin`
    rad from every joint limit along the sweep, whose straight move from the start posture
    touches nothing (`approach_problem`) at Δs = 0 and at each of `deltas` (k, 6; the IK
    seeded from it there), and that moves its joints least: along the sweep (summed over 15
    points) plus the move from the start (its largest joint's). Returns the posture (m,) and
    that travel (rad)."""
    g = task.grasp
    if g is None:
        raise ValueError(f"task {task.name} has no grasp")
    m = load_model(task)
    info = scene_info(task, m)
    d = mujoco.MjData(m)
    q0 = initial_qpos(task, m, info)
    arm, arm_dof = info.arm_qpos[:-2], info.arm_dof[:-2]
    site = m.site(task.robot.tip_site).id
    low, high = m.jnt_range[m.dof_jntid[arm_dof]].T
    rng = np.random.default_rng(seed)
    sweep = np.linspace(task.from_unit(task.initial), g.sweep, 15)
    found: list[tuple[float, np.ndarray]] = []
    first = np.asarray(g.ready, float) if g.ready else task.home[:-2]
    for k in range(candidates):
        q = first if k == 0 else rng.uniform(0.9 * low, 0.9 * high)
        travel, worst = 0.0, 0.0
        for i, value in enumerate(sweep):
            position, rotation = grasp_frame(task, m, d, info, value, q0)
            d.qpos[:] = q0
            q_new, err = solve_pose_ik(
                m,
                d,
                arm_dof,
                arm,
                site,
                position,
                rotation,
                q,
                q,
                iters=400 if i == 0 else 300,
                posture_gain=0.0 if i == 0 else 0.2,
            )
            travel += 0.0 if i == 0 else float(np.abs(q_new - q).max())
            near = float(np.min(np.minimum(q_new - low, high - q_new)))
            worst, q = max(worst, err, 1.0 if near < margin else 0.0), q_new
            if i == 0:
                grasp = q
        if worst < 3e-3:
            found.append((travel + float(np.abs(grasp - task.home[:-2]).max()), grasp))
    position, rotation = grasp_frame(task, m, d, info, task.from_unit(task.initial), q0)
    target = position - rotation.apply([0.0, 0.0, g.standoff])
    for travel, grasp in sorted(found, key=lambda f: f[0]):
        d.qpos[:] = q0
        q_arm, err = solve_pose_ik(m, d, arm_dof, arm, site, target, rotation, grasp, grasp, iters=400)
        q_ready = np.concatenate([q_arm, [g.open, g.open]])
        if err < 3e-3 and not (g.ready_step and _blocked(task, q_arm, deltas)):
            return q_ready, travel
    raise RuntimeError(f"{task.name}: no arm configuration reaches the grasp along the whole sweep")


def _blocked(task: Task, q_arm: np.ndarray, deltas: np.ndarray | None) -> bool:
    """Whether the ready posture seeded from `q_arm` misses its pose or its move strikes
    something at Δs = 0 or one of `deltas`."""
    assert task.grasp is not None
    seeded = replace(task, grasp=replace(task.grasp, ready=tuple(float(v) for v in q_arm)))
    for delta in [np.zeros(6), *([] if deltas is None else deltas)]:
        q_ready, err = ready_at(seeded, delta)
        if err > 3e-3 or approach_problem(seeded, delta, q_ready):
            return True
    return False
