"""The DMP baseline (the paper's "DMG"): the source's fingertip path as a dynamic movement
primitive, moved into the object's new frame, reproduced and turned into joint targets by IK.

1. Replay A_source in the C engine at Δs_source and take the fingertip's path in Cartesian
   space (the robot's start, then one point per control step).
2. Express it in the object base's frame at Δs_source and fit one 3-D DMP to it
   (``movement_primitives.dmp.DMP``, whose forcing term does not scale with the goal).
3. In the object's frame at Δs_target keep the goal and the shape (both are the object's) and
   start from the robot's actual fingertip start, which does not move with the object; reproduce
   the motion and map it back to the world by the target's base pose. Where Δs moves the
   robot instead (a kitchen task's docking error), the object's frame is the world's and the
   start is the fingertip's with the robot moved.
4. Turn each point into joint targets by the demonstrations' damped least-squares IK
   (``demos.solve_ik``), warm-started from the previous step. For a gripper (the kitchen
   tasks) the tip's orientation at each step is the source's, turned with the object, the IK
   is on position and orientation (``demos.solve_pose_ik``), the fingers keep the source's
   targets and the arm's get the demonstrations' gravity offsets (``demos.gravity_targets``).

Deterministic, no gradient: N is 0. It simulates nothing through the solver port (the cost
account stays zero): its work is one C-engine replay of A_source, T + 1 IK solves, and one
C-engine replay of its own actions at Δs_target for the hop's d (``config["dmp"]`` records
them); run_transfer then judges it by its own replay.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np
from movement_primitives.dmp import DMP
from scipy.spatial.transform import Rotation

from ros_difftransfer.bags.records import ActionRecord
from ros_difftransfer.engine.ik import gravity_targets, solve_ik, solve_pose_ik
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.engine.scene import SceneInfo, initial_qpos, load_model, move_base, scene_info
from ros_difftransfer.methods.registry import Problem
from ros_difftransfer.search.result import RunResult
from ros_difftransfer.tasks import Task
from ros_difftransfer.tasks.pose import base_rotation

#: Gaussian basis functions per dimension of the DMP's forcing term: enough to follow the
#: source's 150-step path within about a centimetre (measured at Δs = 0: 5 to 11 mm at worst).
N_WEIGHTS_PER_DIM = 50


@dataclass(frozen=True)
class DMPTransfer:
    """One DMP transfer: the joint targets (T, m), the world fingertip path they were solved for
    (T + 1, 3, the start first), and the source's replayed fingertip path it was fitted to."""

    actions: np.ndarray
    path: np.ndarray
    source_path: np.ndarray


def fingertip_positions(
    m: mujoco.MjModel, d: mujoco.MjData, info: SceneInfo, qpos: np.ndarray, site: str = "fingertip"
) -> np.ndarray:
    """World fingertip positions (n, 3) of arm joint configurations (n, m), by forward kinematics."""
    return tip_poses(m, d, info, qpos, site)[0]


def tip_poses(
    m: mujoco.MjModel, d: mujoco.MjData, info: SceneInfo, qpos: np.ndarray, site: str
) -> tuple[np.ndarray, Rotation]:
    """World positions (n, 3) and orientations of the tip site at joint configurations (n, m)."""
    sid = m.site(site).id
    out, mats = np.empty((len(qpos), 3)), np.empty((len(qpos), 3, 3))
    for k, q in enumerate(qpos):
        d.qpos[info.arm_qpos] = q
        mujoco.mj_kinematics(m, d)
        out[k], mats[k] = d.site_xpos[sid], d.site_xmat[sid].reshape(3, 3)
    return out, Rotation.from_matrix(mats)


def to_object_frame(info: SceneInfo, delta: np.ndarray, points: np.ndarray) -> np.ndarray:
    """World points (n, 3) in the object base's frame once the base is moved by Δs."""
    rot = base_rotation(info.base_quat0, delta)
    return rot.inv().apply(np.asarray(points, float) - info.base_pos0 - np.asarray(delta[:3], float))


def to_world_frame(info: SceneInfo, delta: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (n, 3) given in the object base's frame at Δs, in world coordinates."""
    return info.base_pos0 + np.asarray(delta[:3], float) + base_rotation(info.base_quat0, delta).apply(points)


def reproduce(path: np.ndarray, start: np.ndarray, dt: float, n_weights: int = N_WEIGHTS_PER_DIM) -> np.ndarray:
    """Fit a DMP to `path` (n, 3), one point per `dt`, and reproduce it from `start` to the same goal."""

    t = np.arange(len(path)) * dt
    dmp = DMP(n_dims=path.shape[1], execution_time=float(t[-1]), dt=dt, n_weights_per_dim=n_weights)
    dmp.imitate(t, path)
    dmp.configure(start_y=np.asarray(start, float), goal_y=path[-1])
    _, y = dmp.open_loop()
    if y.shape != path.shape:
        raise RuntimeError(f"the DMP reproduced {y.shape[0]} points for a path of {path.shape[0]}")
    return y


def dmp_transfer(
    task: Task, source: ActionRecord, target: np.ndarray, n_weights: int = N_WEIGHTS_PER_DIM
) -> DMPTransfer:
    """The DMP baseline's joint targets for `task` at Δs `target`, from the source record."""
    m = load_model(task)
    info = scene_info(task, m)
    d = mujoco.MjData(m)
    d.qpos[:] = initial_qpos(task, m, info, source.initial_qpos)
    rep = replay(task, source.actuator_targets, source.delta, source.initial_qpos, source.initial_qvel)
    q0 = np.asarray(source.initial_qpos, float)
    site = task.robot.tip_site
    move_base(m, info.base_body, info.base_pos0, info.base_quat0, source.delta)
    world, turns = tip_poses(m, d, info, np.vstack([q0[None], rep.robot_qpos]), site)
    if task.moves_robot:  # the kitchen stays put: its frame is the world's, the robot's start moves
        move_base(m, info.base_body, info.base_pos0, info.base_quat0, target)
        start = tip_poses(m, d, info, q0[None], site)[0][0]
        path = reproduce(world, start, source.control_dt, n_weights)
    else:
        in_object = to_object_frame(info, source.delta, world)
        start = to_object_frame(info, target, world[:1])[0]
        path = to_world_frame(info, target, reproduce(in_object, start, source.control_dt, n_weights))
    q = q0.copy()
    actions = np.empty_like(source.actuator_targets)
    if task.grasp is None:
        for k, point in enumerate(path[1:]):
            q = solve_ik(m, d, info, point, q, home=task.home, site=site)
            actions[k] = q
        return DMPTransfer(actions=actions, path=path, source_path=world)
    turn = base_rotation(info.base_quat0, target) * base_rotation(info.base_quat0, source.delta).inv()
    if task.moves_robot:
        turn = Rotation.identity()

    move_base(m, info.base_body, info.base_pos0, info.base_quat0, target)
    arm, arm_dof, sid = info.arm_qpos[:-2], info.arm_dof[:-2], m.site(site).id
    for k, point in enumerate(path[1:]):
        q_arm, _ = solve_pose_ik(m, d, arm_dof, arm, sid, point, turn * turns[k + 1], q[:-2], q[:-2])
        q = np.concatenate([q_arm, source.actuator_targets[k, -2:]])
        actions[k] = gravity_targets(m, d, info.arm_qpos, info.arm_dof, q)
    return DMPTransfer(actions=actions, path=path, source_path=world)


def run(problem: Problem) -> RunResult:
    """Reproduce the source's fingertip DMP in the target object's frame; judge it by a C replay."""
    t0 = time.perf_counter()
    task, source, target = problem.task, problem.source, problem.target
    out = dmp_transfer(task, source, target)
    rep = replay(task, out.actions, target)
    hop = problem.attempt(0, rep.distance**2, rep.distance, rep.success)
    config = {
        **problem.config.to_dict(),
        "dmp": {
            "n_weights_per_dim": N_WEIGHTS_PER_DIM,
            "c_engine_replays": 2,
            "c_engine_steps": 2 * source.steps,
            "ik_solves": source.steps,
            "port_simulation": "none: the cost account is zero",
        },
    }
    return problem.straight_result("dmp", [hop], out.actions, "DMP reproduction missed the goal", 0, t0, config)
