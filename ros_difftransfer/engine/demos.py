"""Source demonstrations: scripted fingertip waypoints or a grasp -> inverse kinematics -> PD targets
-> timed for the robot.

A demonstration A_source (T x m) holds the joint position targets of the robot's position
actuators per control step. It is made in the C engine (no JAX) by damped least-squares IK along
the task file's script, timed within the robot's joint limits (:mod:`.timing`: the script's path,
never faster than the script, slower where the limits need it), checked by replaying it, and saved
as a rosbag2 MCAP bag under bags/.

- Waypoints (the paper's tasks): fingertip positions in the object's frame, IK on the position.
- A grasp (a gripper, the kitchen tasks; `tasks.Grasp`): a frame fixed on the handle's body,
  swept by the object joint as the real handle moves; IK on the gripper's position and
  orientation, each step's joints kept close to the last; the fingers open, then shut; each
  target offset by the gravity load of its posture over the actuator's stiffness, so that the
  position servo holds the posture it is given.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from ros_difftransfer.bags import ActionRecord, JointStateFrame, read_actions, write_demo_bag
from ros_difftransfer.engine.ik import gravity_targets, solve_ik, solve_pose_ik
from ros_difftransfer.engine.judge import judge
from ros_difftransfer.engine.replay import Replay, replay
from ros_difftransfer.engine.scene import (
    SceneInfo,
    control_dt,
    initial_qpos,
    load_model,
    move_base,
    scene_facts,
    scene_info,
)
from ros_difftransfer.engine.timing import retime
from ros_difftransfer.tasks import Task
from ros_difftransfer.tasks.pose import object_to_world


def fingertip_path(task: Task, info: SceneInfo, delta: np.ndarray, home_tip: np.ndarray) -> np.ndarray:
    """World fingertip targets per control step (T, 3), linear between the task's waypoints.

    Before the first waypoint the tip stays at its home position."""
    steps = [0] + [w.step for w in task.waypoints]
    pts = [home_tip] + [
        object_to_world(info.base_pos0, info.base_quat0, delta, np.asarray(w.position))
        if w.frame == "object"
        else np.asarray(w.position, float)
        for w in task.waypoints
    ]
    t = np.arange(1, task.steps + 1)
    return np.stack([np.interp(t, steps, [p[k] for p in pts]) for k in range(3)], axis=1)


def make_demo(task: Task, delta: np.ndarray | None = None) -> np.ndarray:
    """A_source (T, m) for `task` at Δs (default 0): its script, timed within the robot's limits."""
    script = scripted_demo(task, np.zeros(6) if delta is None else np.asarray(delta, float))
    return retime(script, task.home, task.robot.limits, control_dt(task), task.steps)


def scripted_demo(task: Task, delta: np.ndarray) -> np.ndarray:
    """The joint targets (T, m) of `task`'s scripted waypoints or grasp at Δs, at the script's own pace."""
    if task.grasp is not None:
        return grasp_ik(task, delta)[0]
    m = load_model(task)
    info = scene_info(task, m)
    d = mujoco.MjData(m)
    d.qpos[:] = initial_qpos(task, m, info)
    mujoco.mj_kinematics(m, d)
    home_tip = np.array(d.site(task.robot.tip_site).xpos)
    path = fingertip_path(task, info, delta, home_tip)
    q = task.home.copy()
    actions = np.empty((task.steps, len(q)))
    for t, target in enumerate(path):
        q = solve_ik(m, d, info, target, q, home=task.home, site=task.robot.tip_site)
        actions[t] = q
    return actions


def grasp_frame(
    task: Task, m: mujoco.MjModel, d: mujoco.MjData, info: SceneInfo, value: float, q0: np.ndarray
) -> tuple[np.ndarray, Rotation]:
    """The gripper's target pose with the object joint at `value` (rad or m): the task's grasp
    frame on its handle's body, turned with the handle by the grasp's `follow` fraction."""
    g = task.grasp
    assert g is not None
    local = Rotation.from_matrix(np.column_stack([np.cross(g.fingers, g.approach), g.fingers, g.approach]))

    def at(v: float) -> tuple[np.ndarray, Rotation]:
        d.qpos[:] = q0
        d.qpos[info.object_qpos] = v
        mujoco.mj_kinematics(m, d)
        body = m.body(g.body).id
        rot = Rotation.from_matrix(d.xmat[body].reshape(3, 3))
        return d.xpos[body] + rot.apply(g.position), rot * local

    position, rotation = at(value)
    if g.follow != 1.0:
        _, start = at(float(q0[info.object_qpos]))
        rotation = Rotation.from_rotvec(g.follow * (rotation * start.inv()).as_rotvec()) * start
    return position, rotation


def grasp_schedule(task: Task) -> np.ndarray:
    """Per control step (T, 3): the object joint value the grasp frame is at, the standoff back
    along the approach (m), and the fingers' target (m), from the grasp's phases (before
    `ready_step` the arm is on its way to the ready posture, which this schedule's first row holds)."""
    g = task.grasp
    assert g is not None
    v0 = task.from_unit(task.initial)
    marks = [0, g.ready_step, g.reach, g.close, g.sweep_step, task.steps]
    keys = np.array(
        [
            [v0, g.standoff, g.open],
            [v0, g.standoff, g.open],
            [v0, 0.0, g.open],
            [v0, 0.0, g.closed],
            [g.sweep, 0.0, g.closed],
            [g.sweep, 0.0, g.closed],
        ]
    )
    t = np.arange(1, task.steps + 1)
    return np.stack([np.interp(t, marks, keys[:, k]) for k in range(3)], axis=1)


def ready_path(task: Task, q_ready: np.ndarray, n: int | None = None) -> np.ndarray:
    """The joint postures (n, m; by default the grasp's `ready_step`) of the move from the
    task's home to `q_ready`: a straight line in joint space, the last at `q_ready`."""
    if n is None:
        assert task.grasp is not None
        n = task.grasp.ready_step
    s = np.arange(1, n + 1)[:, None] / max(n, 1)
    return task.home + s * (q_ready - task.home)


def grasp_ik(task: Task, delta: np.ndarray, steps: int | None = None) -> tuple[np.ndarray, float]:
    """A grasp task's demonstration at Δs (its first `steps` control steps; all by default) and
    the largest position error (m) its IK left."""
    return grasp_plan(task, delta, steps)[:2]


def ready_at(task: Task, delta: np.ndarray) -> tuple[np.ndarray, float]:
    """The ready posture (m,) at Δs, the gripper `standoff` back from its grasp (IK seeded from
    the grasp's `ready`; the task's home when it has no `ready_step`), and its IK's position error (m)."""
    return grasp_plan(task, delta, 0)[2:]


def grasp_plan(task: Task, delta: np.ndarray, steps: int | None) -> tuple[np.ndarray, float, np.ndarray, float]:
    """`grasp_ik` and `ready_at` in one pass: the first `steps` actions, their IK's largest
    error (m, the ready posture's included), the ready posture and its IK's error."""
    g = task.grasp
    assert g is not None
    m = load_model(task)
    info = scene_info(task, m)
    move_base(m, info.base_body, info.base_pos0, info.base_quat0, delta)
    d = mujoco.MjData(m)
    q0 = initial_qpos(task, m, info)
    arm, fingers = info.arm_qpos[:-2], info.arm_qpos[-2:]
    arm_dof = info.arm_dof[:-2]
    site = m.site(task.robot.tip_site).id
    schedule = grasp_schedule(task)
    q = task.home.copy()
    worst = ready_err = 0.0
    if g.ready_step:
        value, standoff, finger = schedule[0]
        position, rotation = grasp_frame(task, m, d, info, value, q0)
        d.qpos[:] = q0
        seed = np.asarray(g.ready, float)
        q_arm, ready_err = solve_pose_ik(
            m, d, arm_dof, arm, site, position - rotation.apply([0.0, 0.0, standoff]), rotation, seed, seed, iters=400
        )
        q = np.concatenate([q_arm, [finger, finger]])
        worst = ready_err
    q_ready = q.copy()
    path = ready_path(task, q_ready)
    actions = np.empty((task.steps, len(q)))
    for t, (value, standoff, finger) in enumerate(schedule[:steps]):
        if t < g.ready_step:
            q = path[t]
        else:
            position, rotation = grasp_frame(task, m, d, info, value, q0)
            d.qpos[:] = q0
            q_arm, err = solve_pose_ik(
                m, d, arm_dof, arm, site, position - rotation.apply([0.0, 0.0, standoff]), rotation, q[:-2], q[:-2]
            )
            worst = max(worst, err)
            q = np.concatenate([q_arm, [finger, finger]])
        d.qpos[:] = q0
        actions[t] = gravity_targets(m, d, np.concatenate([arm, fingers]), info.arm_dof, q)
    return actions[:steps], worst, q_ready, ready_err


def action_record(
    task: Task, actions: np.ndarray, delta: np.ndarray, robot_q0: np.ndarray | None = None
) -> ActionRecord:
    """Everything a replay of `actions` needs: task, scene and its hash, Δs, dt, initial state
    (the scene's hash and dt come from `scene_facts`, computed once per task)."""
    facts = scene_facts(task)
    return ActionRecord(
        task=task.name,
        scene_file=task.scene,
        scene_sha256=facts.sha256,
        delta=np.asarray(delta, float),
        control_dt=facts.control_dt,
        joint_names=task.joint_names,
        actuator_targets=np.asarray(actions, float),
        initial_qpos=np.asarray(task.home if robot_q0 is None else robot_q0, float),
        initial_qvel=np.zeros(len(task.robot.joints)),
    )


def joint_state_frames(task: Task, rep: Replay, control_dt: float) -> list[JointStateFrame]:
    """The JointState stream of a replay, one frame per control step (robot, then object joint)."""
    object_joint = task.object_joint
    names = task.joint_names + [object_joint]
    frames = []
    for t in range(len(rep.object_joint)):
        pos = np.append(rep.robot_qpos[t], rep.object_joint[t])
        vel = np.append(rep.robot_qvel[t], np.nan)
        frames.append(JointStateFrame(t=(t + 1) * control_dt, names=names, position=pos, velocity=vel))
    return frames


def save_demo(task: Task, actions: np.ndarray, path: Path | None = None, *, force: bool = False) -> Path:
    """Write A_source as a demonstration bag (refuses to replace one unless `force`)."""
    path = task.source_bag if path is None else Path(path)
    if path.exists() and force:
        shutil.rmtree(path)
    record = action_record(task, actions, np.zeros(6))
    rep = replay(task, actions, np.zeros(6))
    return write_demo_bag(path, record, joint_state_frames(task, rep, record.control_dt))


def load_source(task: Task, bag: Path | str | None = None) -> ActionRecord:
    """A_source of `task` from its demonstration bag (or any recorded bag with actions).

    Refuses a bag of another task or of a scene that has changed since it was recorded."""
    path = task.source_bag if bag is None else Path(bag)
    if not path.exists():
        raise FileNotFoundError(f"no source demonstration at {path}: run `difftransfer demos --task {task.name}`")
    record = read_actions(path)
    if record.task != task.name:
        raise ValueError(f"{path} holds actions for task {record.task!r}, not {task.name!r}")
    if record.scene_sha256 != scene_facts(task).sha256:
        raise ValueError(
            f"{path} was recorded on another version of {task.scene}: "
            f"regenerate it with `difftransfer demos --task {task.name} --force`"
        )
    return record


def generate_demos(tasks: list[Task], *, force: bool = False) -> list[tuple[str, float, bool, Path]]:
    """Make, verify (C engine; for a task with a benchmark, also by the benchmark's own judge)
    and save the source demonstration of each task."""
    out = []
    for task in tasks:
        name = task.name
        actions = make_demo(task)
        rep = replay(task, actions, np.zeros(6))
        if not rep.success:
            raise RuntimeError(
                f"the scripted demonstration of {name} fails (d = {rep.distance:.3g} {task.unit}); "
                "its waypoints no longer fit the scene"
            )
        if task.benchmark is not None:
            verdict = judge(task, actions, np.zeros(6), scene_facts(task).control_dt)
            if not verdict.success:
                raise RuntimeError(
                    f"the scripted demonstration of {name} fails the benchmark's own check "
                    f"({verdict.element}: distance {verdict.distance:.3g} >= {verdict.threshold})"
                )
        out.append((name, rep.distance, rep.success, save_demo(task, actions, force=force)))
    return out
