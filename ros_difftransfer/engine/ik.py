"""Inverse kinematics in the C engine: a site to a position, or to a pose, by damped least squares,
and the position targets under which gravity-loaded servos hold a posture."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from ros_difftransfer.engine.scene import SceneInfo


@dataclass(frozen=True)
class Steps:
    """How a damped least-squares IK iterates: at most `iters` steps of J⁺ e (J Jᵀ damped by
    `damping`²), each also pulling by `posture_gain` toward the reference posture in J's null
    space, until the error's norm is under `tol`."""

    iters: int
    damping: float
    posture_gain: float
    tol: float


#: solve_ik's steps: a position alone, to 10 µm.
POSITION_STEPS = Steps(iters=60, damping=0.02, posture_gain=0.05, tol=1e-5)


def _least_squares(
    m: mujoco.MjModel,
    d: mujoco.MjData,
    joints: tuple[np.ndarray, np.ndarray],
    q_init: np.ndarray,
    q_ref: np.ndarray,
    error: Callable[[], np.ndarray],
    jacobian: Callable[[], np.ndarray],
    steps: Steps,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Joints (qpos addresses, dofs) from `q_init` by damped least-squares steps on the task error
    `error()` and its Jacobian's columns for the dofs `jacobian()`, both read from `d` at the
    posture, its kinematics computed. The joints, inside their ranges, and the error last
    computed (None without a step)."""
    qadr, dofs = joints
    q = np.array(q_init, float)
    low, high = m.jnt_range[m.dof_jntid[dofs]].T
    err = None
    for _ in range(steps.iters):
        d.qpos[qadr] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        err = error()
        if np.linalg.norm(err) < steps.tol:
            break
        j = jacobian()
        pinv = j.T @ np.linalg.inv(j @ j.T + steps.damping**2 * np.eye(len(err)))
        dq = pinv @ err + (np.eye(len(q)) - pinv @ j) @ (steps.posture_gain * (q_ref - q))
        q = np.clip(q + dq, low + 1e-3, high - 1e-3)
    return q, err


def solve_ik(
    m: mujoco.MjModel,
    d: mujoco.MjData,
    info: SceneInfo,
    target: np.ndarray,
    q_init: np.ndarray,
    *,
    home: np.ndarray | None = None,
    site: str = "fingertip",
    steps: Steps = POSITION_STEPS,
) -> np.ndarray:
    """Arm joints that put the fingertip (`site`) at `target`, pulled toward `home` (default:
    `q_init`) in the null space."""
    sid = m.site(site).id
    jac = np.zeros((3, m.nv))

    def jacobian() -> np.ndarray:
        mujoco.mj_jacSite(m, d, jac, None, sid)
        return jac[:, info.arm_dof]

    home = np.asarray(q_init if home is None else home, float)
    joints = (info.arm_qpos, info.arm_dof)
    return _least_squares(m, d, joints, q_init, home, lambda: target - d.site_xpos[sid], jacobian, steps)[0]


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
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))

    def error() -> np.ndarray:
        e_r = (rotation * Rotation.from_matrix(d.site_xmat[site].reshape(3, 3)).inv()).as_rotvec()
        return np.concatenate([position - d.site_xpos[site], rotation_weight * e_r])

    def jacobian() -> np.ndarray:
        mujoco.mj_jacSite(m, d, jp, jr, site)
        return np.vstack([jp[:, dofs], rotation_weight * jr[:, dofs]])

    steps = Steps(iters, damping, posture_gain, tol=1e-6)
    q, err = _least_squares(m, d, (qadr, dofs), q_init, q_ref, error, jacobian, steps)
    return q, np.inf if err is None else float(np.linalg.norm(err[:3]))


def gravity_targets(
    m: mujoco.MjModel, d: mujoco.MjData, qadr: np.ndarray, dofs: np.ndarray, q: np.ndarray
) -> np.ndarray:
    """Position targets under which the servos hold posture `q` against gravity at rest: q plus
    the gravity load over each actuator's stiffness kp (one actuator per joint, in order)."""
    d.qpos[qadr] = q
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    return q + d.qfrc_bias[dofs] / m.actuator_gainprm[: len(q), 0]
