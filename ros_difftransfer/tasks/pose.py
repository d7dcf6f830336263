"""The object base's pose after a task-space change Δs, and Δs of a target pose, in NumPy.

Δs = (dx, dy, dz, droll, dpitch, dyaw): translation in the world frame, rotation
R = Rz(yaw) Ry(pitch) Rx(roll) about the base origin, applied before the source orientation
(:mod:`.types`). The C-engine replay and the demonstrations place the object with these
functions; the MJX rollout has its own traced copy (``sim.simulator.base_pose``), tested
against them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from ros_difftransfer.tasks.types import DELTA_NAMES, Task


def base_rotation(quat0: np.ndarray, delta: np.ndarray) -> Rotation:
    """The base's orientation after Δs, from its source quaternion ``quat0`` (w, x, y, z)."""
    r0 = Rotation.from_quat([quat0[1], quat0[2], quat0[3], quat0[0]])
    return Rotation.from_euler("ZYX", [delta[5], delta[4], delta[3]]) * r0


def base_pose(pos0: np.ndarray, quat0: np.ndarray, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position and quaternion (w, x, y, z) of the base after Δs from its source pose."""
    x, y, z, w = base_rotation(quat0, delta).as_quat()
    return np.asarray(pos0, float) + np.asarray(delta[:3], float), np.array([w, x, y, z])


def object_to_world(pos0: np.ndarray, quat0: np.ndarray, delta: np.ndarray, point: np.ndarray) -> np.ndarray:
    """A point given in the base's frame, in world coordinates once the base is moved by Δs."""
    return np.asarray(pos0, float) + np.asarray(delta[:3], float) + base_rotation(quat0, delta).apply(point)


def _rot_xyzw(q: np.ndarray, field: str) -> Rotation:
    q = np.asarray(q, float)
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise ValueError(f"{field}: a quaternion is 4 finite numbers (x, y, z, w), got {q.tolist()}")
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > 1e-3:
        raise ValueError(f"{field}: not a unit quaternion (x, y, z, w): its norm is {norm:.4g}")
    return Rotation.from_quat(q / norm)


def delta_of_pose(
    world_source: tuple[np.ndarray, np.ndarray],
    frame_source: tuple[np.ndarray, np.ndarray],
    target: tuple[np.ndarray, np.ndarray],
) -> np.ndarray:
    """Δs that puts the object base at pose `target` (position, quaternion x y z w, REP 103),
    given in a frame F in which the base's source pose is `frame_source`; `world_source` is the
    same source pose in the scene's world (position, quaternion w x y z, as MuJoCo has it).

    F is placed in the world by the two source poses (T_wF = T_wS · T_FS⁻¹), the target carried
    into the world through it, and Δs read off as :func:`base_pose` defines it: translation in
    the world, rotation R_target · R_source⁻¹ as Rz(yaw) Ry(pitch) Rx(roll)."""
    p_ws, q_ws = np.asarray(world_source[0], float), np.asarray(world_source[1], float)
    r_ws = Rotation.from_quat([q_ws[1], q_ws[2], q_ws[3], q_ws[0]])
    r_fs = _rot_xyzw(frame_source[1], "source orientation")
    r_wf = r_ws * r_fs.inv()
    p_wf = p_ws - r_wf.apply(np.asarray(frame_source[0], float))
    p_ft = np.asarray(target[0], float)
    if p_ft.shape != (3,) or not np.all(np.isfinite(p_ft)):
        raise ValueError(f"position: 3 finite numbers (x, y, z), got {p_ft.tolist()}")
    r_wt = r_wf * _rot_xyzw(target[1], "orientation")
    yaw, pitch, roll = (r_wt * r_ws.inv()).as_euler("ZYX")
    return np.concatenate([p_wf + r_wf.apply(p_ft) - p_ws, [roll, pitch, yaw]])


def pose_of_delta(
    world_source: tuple[np.ndarray, np.ndarray], frame_source: tuple[np.ndarray, np.ndarray], delta: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The object base's pose (position, quaternion x y z w) in frame F after Δs: the inverse of
    :func:`delta_of_pose`."""
    p_ws, q_ws = np.asarray(world_source[0], float), np.asarray(world_source[1], float)
    r_ws = Rotation.from_quat([q_ws[1], q_ws[2], q_ws[3], q_ws[0]])
    r_wf = r_ws * _rot_xyzw(frame_source[1], "source orientation").inv()
    p_wf = p_ws - r_wf.apply(np.asarray(frame_source[0], float))
    p_wt, q_wt = base_pose(p_ws, np.asarray(q_ws, float), np.asarray(delta, float))
    r_wt = Rotation.from_quat([q_wt[1], q_wt[2], q_wt[3], q_wt[0]])
    return r_wf.inv().apply(p_wt - p_wf), (r_wf.inv() * r_wt).as_quat()


Pose = tuple[np.ndarray, np.ndarray]


def _frame_source(task: Task, world: Pose) -> Pose:
    """A task's object base at Δs = 0 in its ROS frame (x y z w): the task file's ``ros.source_pose``,
    else its pose in the scene's world (`world`, w x y z)."""
    if task.ros.source_position is None:
        w, x, y, z = world[1]
        return np.asarray(world[0], float), np.array([x, y, z, w])
    return np.asarray(task.ros.source_position, float), np.asarray(task.ros.source_orientation, float)


#: What a PoseStamped's fields are called in the messages of a refused pose.
POSE_FIELDS = ("header.frame_id", "pose.position", "pose.orientation")


def task_delta_of_pose(
    task: Task,
    world_source: Pose,
    frame: str,
    position: Any,
    orientation: Any,
    fields: tuple[str, str, str] = POSE_FIELDS,
) -> np.ndarray:
    """Δs of `task` that puts its object base at a target pose given in `frame` (the task file's
    ``ros.frame``), checked: another frame, a non-unit quaternion or a pose outside the task's
    bounds is a ValueError naming the field, by `fields` (frame, position, orientation).
    `world_source` is the base's pose at Δs = 0 in the scene's world (position, quaternion w x y
    z: the engine's ``SceneFacts.base_pose0``)."""
    if frame != task.ros.frame:
        raise ValueError(
            f"{fields[0]}: {frame!r} is not the frame of task {task.name}'s poses, "
            f"{task.ros.frame!r} (its task file's ros.frame); transform the pose into it first"
        )
    source = _frame_source(task, world_source)
    try:
        delta = delta_of_pose(world_source, source, (np.asarray(position, float), np.asarray(orientation, float)))
    except ValueError as exc:
        which, _, why = str(exc).partition(": ")
        raise ValueError(f"{fields[1] if which == 'position' else fields[2]}: {why}") from None
    low, high = (b[:6] for b in task.bounds)  # a pose is Δs alone: a shape parameter is no pose
    bad = [i for i in range(6) if not low[i] - 1e-9 <= delta[i] <= high[i] + 1e-9]
    if bad:
        parts = [f"{DELTA_NAMES[i]}={delta[i]:.4g} not in [{low[i]:.4g}, {high[i]:.4g}]" for i in bad]
        names = sorted({fields[1] if i < 3 else fields[2] for i in bad}, key=fields.index)
        raise ValueError(
            f"{' and '.join(names)}: the pose is outside the bounds of task {task.name}: it moves "
            "the object base by " + "; ".join(parts)
        )
    return np.clip(delta, low, high)


def task_pose_of_delta(task: Task, world_source: Pose, delta: Any) -> Pose:
    """The object base's pose (position, quaternion x y z w) in the task's ROS frame after Δs
    (`world_source`: as for :func:`task_delta_of_pose`)."""
    return pose_of_delta(world_source, _frame_source(task, world_source), np.asarray(delta, float))
