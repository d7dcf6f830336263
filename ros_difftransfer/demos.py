"""Source demonstrations: scripted fingertip waypoints -> inverse kinematics -> PD targets.

A demonstration A_source (T x m) holds the joint position targets of the arm's position
actuators per control step. It is made in the C engine (no JAX) by damped least-squares IK on
the fingertip, checked by replaying it, and saved as a rosbag2 MCAP bag under bags/.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import mujoco
import numpy as np

from ros_difftransfer.bags import ActionRecord, JointStateFrame, read_actions, write_demo_bag
from ros_difftransfer.pose import object_to_world
from ros_difftransfer.scene import SceneInfo, initial_qpos, load_model, scene_facts, scene_info
from ros_difftransfer.tasks import ROBOT_HOME, ROBOT_JOINTS, Task, get_task
from ros_difftransfer.verify import Replay, replay


def fingertip_path(task: Task, info: SceneInfo, delta: np.ndarray, home_tip: np.ndarray) -> np.ndarray:
    """World fingertip targets per control step (T, 3), linear between the task's waypoints.

    Before the first waypoint the tip stays at its home position."""
    steps = [0] + [w.step for w in task.waypoints]
    pts = [home_tip] + [object_to_world(info.base_pos0, info.base_quat0, delta, np.asarray(w.position))
                        if w.frame == "object"
                        else np.asarray(w.position, float) for w in task.waypoints]
    t = np.arange(1, task.steps + 1)
    return np.stack([np.interp(t, steps, [p[k] for p in pts]) for k in range(3)], axis=1)


def solve_ik(m: mujoco.MjModel, d: mujoco.MjData, info: SceneInfo, target: np.ndarray,
             q_init: np.ndarray, iters: int = 60, damping: float = 0.02, posture_gain: float = 0.05) -> np.ndarray:
    """Arm joints that put the fingertip at `target` (damped least squares, posture in the null space)."""
    site = m.site("fingertip").id
    q = np.array(q_init, float)
    home = np.asarray(ROBOT_HOME)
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


def make_demo(task: Task, delta: np.ndarray | None = None) -> np.ndarray:
    """A_source (T, m) for `task` at Δs (default 0) from its scripted waypoints."""
    delta = np.zeros(6) if delta is None else np.asarray(delta, float)
    m = load_model(task)
    info = scene_info(task, m)
    d = mujoco.MjData(m)
    d.qpos[:] = initial_qpos(task, m, info)
    mujoco.mj_kinematics(m, d)
    home_tip = np.array(d.site("fingertip").xpos)
    path = fingertip_path(task, info, delta, home_tip)
    q = np.asarray(ROBOT_HOME, float)
    actions = np.empty((task.steps, len(q)))
    for t, target in enumerate(path):
        q = solve_ik(m, d, info, target, q)
        actions[t] = q
    return actions


def action_record(task: Task, actions: np.ndarray, delta: np.ndarray, robot_q0: np.ndarray | None = None) -> ActionRecord:
    """Everything a replay of `actions` needs: task, scene and its hash, Δs, dt, initial state
    (the scene's hash and dt come from `scene_facts`, computed once per task)."""
    facts = scene_facts(task.name)
    return ActionRecord(
        task=task.name,
        scene_file=task.scene,
        scene_sha256=facts.sha256,
        delta=np.asarray(delta, float),
        control_dt=facts.control_dt,
        joint_names=list(ROBOT_JOINTS),
        actuator_targets=np.asarray(actions, float),
        initial_qpos=np.asarray(ROBOT_HOME if robot_q0 is None else robot_q0, float),
        initial_qvel=np.zeros(len(ROBOT_JOINTS)),
    )


def joint_state_frames(rep: Replay, control_dt: float, object_joint: str | None = None) -> list[JointStateFrame]:
    """The JointState stream of a replay, one frame per control step (robot, then object joint)."""
    names = list(ROBOT_JOINTS) + ([object_joint] if object_joint else [])
    frames = []
    for t in range(len(rep.object_joint)):
        pos = np.append(rep.robot_qpos[t], rep.object_joint[t]) if object_joint else rep.robot_qpos[t]
        vel = np.append(rep.robot_qvel[t], np.nan) if object_joint else rep.robot_qvel[t]
        frames.append(JointStateFrame(t=(t + 1) * control_dt, names=names, position=pos, velocity=vel))
    return frames


def save_demo(task: Task, actions: np.ndarray, path: Path | None = None, *, force: bool = False) -> Path:
    """Write A_source as a demonstration bag (refuses to replace one unless `force`)."""
    path = task.source_bag if path is None else Path(path)
    if path.exists() and force:
        shutil.rmtree(path)
    record = action_record(task, actions, np.zeros(6))
    rep = replay(task, actions, np.zeros(6))
    return write_demo_bag(path, record, joint_state_frames(rep, record.control_dt, task.object_joint))


def load_source(task: Task, bag: Path | str | None = None) -> ActionRecord:
    """A_source of `task` from its demonstration bag (or any recorded bag with actions).

    Refuses a bag of another task or of a scene that has changed since it was recorded."""
    path = task.source_bag if bag is None else Path(bag)
    if not path.exists():
        raise FileNotFoundError(f"no source demonstration at {path}: run `difftransfer demos --task {task.name}`")
    record = read_actions(path)
    if record.task != task.name:
        raise ValueError(f"{path} holds actions for task {record.task!r}, not {task.name!r}")
    if record.scene_sha256 != scene_facts(task.name).sha256:
        raise ValueError(f"{path} was recorded on another version of {task.scene}: "
                         f"regenerate it with `difftransfer demos --task {task.name} --force`")
    return record


def generate_demos(names: list[str], *, force: bool = False) -> list[tuple[str, float, bool, Path]]:
    """Make, verify (C engine) and save the source demonstration of each task."""
    out = []
    for name in names:
        task = get_task(name)
        actions = make_demo(task)
        rep = replay(task, actions, np.zeros(6))
        if not rep.success:
            raise RuntimeError(f"the scripted demonstration of {name} fails (d = {rep.distance:.3g} {task.unit}); "
                               "its waypoints no longer fit the scene")
        out.append((name, rep.distance, rep.success, save_demo(task, actions, force=force)))
    return out
