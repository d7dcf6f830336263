"""Inverse kinematics in the C engine: a site to a position, or to a pose, by damped least squares,
and the position targets under which gravity-loaded servos hold a posture."""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from ros_difftransfer.engine.scene import SceneInfo


def solve_ik(
    m: mujoco.MjModel,
    d: mujoco.MjData,
    info: SceneInfo,
    target: np.ndarray,
    q_init: np.ndarray,
    iters: int = 60,
    damping: float = 0.02,
    posture_gain: float = 0.05,
    home: np.ndarray | None = None,
    site: str = "fingertip",
) -> np.ndarray:
    """Arm joints that put the fingertip at `target` (damped least squares, posture in the null space)."""
    site = m.site(site).id
    q = np.array(q_init, float)
    home = np.asarray(q_init if home is None else home, float)
    low, high = m.jnt_range[[m.dof_jntid[i] for i in info.arm_dof]].T
    jac = np.zeros((3, m.nv))
    for _ in range(iters):
        d.qpos[info.arm_qpos] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        err = target - d.site_xpos[site]
        if np.linalg.norm(err) < 1e-5:
            break
        mujoco.mj_jacSite(m, d, jac, None, site)
        j = jac[:, info.arm_dof]
        jj = j @ j.T + damping**2 * np.eye(3)
        pinv = j.T @ np.linalg.inv(jj)
        dq = pinv @ err + (np.eye(len(q)) - pinv @ j) @ (posture_gain * (home - q))
        q = np.clip(q + dq, low + 1e-3, high - 1e-3)
    return q


def solve_pose_ik(
    m: mujoco.MjModel,
    d: mujoco.MjData,
    dofs: np.ndarray,
    qadr: np.ndarray,
    site: int,
    position: np.ndarray,
    rotation: Rotation,
    q_init: np.ndarray,
    q_ref: np.ndarray,
    iters: int = 200,
    damping: float = 0.03,
    posture_gain: float = 0.2,
    rotation_weight: float = 0.5,
) -> tuple[np.ndarray, float]:
    """Joints (of `dofs`) that put `site` at `position` with `rotation` (damped least squares,
    pulled toward `q_ref` in the null space); the joints and the position error left (m).
    `d.qpos` holds the rest of the scene's state."""
    q = np.array(q_init, float)
    low, high = m.jnt_range[m.dof_jntid[dofs]].T
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    err_p = np.inf
    for _ in range(iters):
        d.qpos[qadr] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        e_p = position - d.site_xpos[site]
        e_r = (rotation * Rotation.from_matrix(d.site_xmat[site].reshape(3, 3)).inv()).as_rotvec()
        err = np.concatenate([e_p, rotation_weight * e_r])
        err_p = float(np.linalg.norm(e_p))
        if np.linalg.norm(err) < 1e-6:
            break
        mujoco.mj_jacSite(m, d, jp, jr, site)
        j = np.vstack([jp[:, dofs], rotation_weight * jr[:, dofs]])
        pinv = j.T @ np.linalg.inv(j @ j.T + damping**2 * np.eye(6))
        dq = pinv @ err + (np.eye(len(q)) - pinv @ j) @ (posture_gain * (q_ref - q))
        q = np.clip(q + dq, low + 1e-3, high - 1e-3)
    return q, err_p


def gravity_targets(
    m: mujoco.MjModel, d: mujoco.MjData, qadr: np.ndarray, dofs: np.ndarray, q: np.ndarray
) -> np.ndarray:
    """Position targets under which the servos hold posture `q` against gravity at rest: q plus
    the gravity load over each actuator's stiffness kp (one actuator per joint, in order)."""
    d.qpos[qadr] = q
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    return q + d.qfrc_bias[dofs] / m.actuator_gainprm[: len(q), 0]
