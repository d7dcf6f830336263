"""A replay as ROS viewers draw it: the scene's geoms as markers, its bodies as a TF tree per frame.

Each body of the MJCF is a TF frame named after it (the world body is ``world``); each visible
geom is a Marker fixed in its body's frame (a capsule is a cylinder and two spheres), so the TF
tree alone animates the robot and the object. The result bags carry both (bags.write_result_bag's
``scene_shapes`` and ``scene_frames``), so Foxglove or RViz, with ``world`` as the fixed frame,
show the final replay with no project code. C engine only: no JAX, no ROS.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from ros_difftransfer.bags import SceneFrame, SceneShape
from ros_difftransfer.bags.records import MARKER_CUBE, MARKER_CYLINDER, MARKER_SPHERE
from ros_difftransfer.engine.replay import Replay
from ros_difftransfer.engine.scene import scene_info, visual_model
from ros_difftransfer.engine.shape import visual_model_at
from ros_difftransfer.tasks import Task
from ros_difftransfer.tasks.pose import base_pose

WORLD_FRAME = "world"
_VISIBLE_GROUPS = 3  # MuJoCo shows geom groups 0-2 by default; higher ones are hidden helpers


def frame_names(m: mujoco.MjModel) -> list[str]:
    """The TF frame of each body: its MJCF name, ``world`` for the world, ``body<i>`` if unnamed."""
    names = []
    for b in range(m.nbody):
        name = m.body(b).name
        names.append(WORLD_FRAME if b == 0 else (name or f"body{b}"))
    return names


def _namespace(m: mujoco.MjModel, body: int, object_root: int, robot_root: int) -> str:
    """`object` for the articulated object's bodies, `robot` for the arm's, `scene` otherwise."""
    while body > 0:
        if body == object_root:
            return "object"
        if body == robot_root:
            return "robot"
        body = int(m.body_parentid[body])
    return "scene"


def scene_shapes(task: Task, m: mujoco.MjModel) -> list[SceneShape]:
    """The visible geoms of the task's scene as shapes in their bodies' frames."""
    names = frame_names(m)
    root = scene_info(task, m).base_body
    robot_root = int(m.body_parentid[m.jnt_bodyid[m.joint(task.robot.joints[0]).id]])  # the arm's base link
    shapes: list[SceneShape] = []
    for g in range(m.ngeom):
        rgba = m.mat_rgba[m.geom_matid[g]] if m.geom_matid[g] >= 0 else m.geom_rgba[g]
        if m.geom_group[g] >= _VISIBLE_GROUPS or rgba[3] <= 0:
            continue
        body = int(m.geom_bodyid[g])
        pos = np.array(m.geom_pos[g])
        rot = Rotation.from_quat(m.geom_quat[g], scalar_first=True)
        size = np.array(m.geom_size[g])
        kind = int(m.geom_type[g])
        parts: list[tuple[int, np.ndarray, np.ndarray]] = []  # (marker type, position in the body, scale)
        if kind == mujoco.mjtGeom.mjGEOM_BOX:
            parts.append((MARKER_CUBE, pos, 2 * size))
        elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            parts.append((MARKER_SPHERE, pos, np.full(3, 2 * size[0])))
        elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
            parts.append((MARKER_SPHERE, pos, 2 * size))
        elif kind in (int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_CAPSULE)):
            r, half = size[0], size[1]
            parts.append((MARKER_CYLINDER, pos, np.array([2 * r, 2 * r, 2 * half])))
            if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                axis = rot.apply([0.0, 0.0, half])
                parts += [
                    (MARKER_SPHERE, pos + axis, np.full(3, 2 * r)),
                    (MARKER_SPHERE, pos - axis, np.full(3, 2 * r)),
                ]
        elif kind == mujoco.mjtGeom.mjGEOM_PLANE:
            extent = [2 * s if s > 0 else 4.0 for s in size[:2]]
            parts.append((MARKER_CUBE, pos, np.array([*extent, 0.002])))
        else:  # meshes, height fields, SDFs: not in this project's scenes
            continue
        ns = _namespace(m, body, root, robot_root)
        for k, (shape, where, scale) in enumerate(parts):
            shapes.append(
                SceneShape(
                    frame_id=names[body],
                    ns=ns,
                    id=3 * g + k,
                    shape=shape,
                    position=where,
                    orientation=rot.as_quat(),
                    scale=scale,
                    color=rgba,
                )
            )
    return shapes


def scene_frames(task: Task, m: mujoco.MjModel, qpos: np.ndarray, control_dt: float) -> list[SceneFrame]:
    """The TF tree (each body relative to its parent) at every row of `qpos`, frame k at (k + 1) dt,
    as the replay's JointState stream is stamped. `m` must have the object base already moved."""
    names = frame_names(m)
    parents = [names[int(m.body_parentid[b])] for b in range(1, m.nbody)]
    children = names[1:]
    parent_ids = np.array(m.body_parentid[1:], int)
    d = mujoco.MjData(m)
    frames = []
    for k, q in enumerate(np.asarray(qpos, float)):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        inv = Rotation.from_quat(d.xquat[parent_ids], scalar_first=True).inv()
        translations = inv.apply(d.xpos[1:] - d.xpos[parent_ids])
        rotations = (inv * Rotation.from_quat(d.xquat[1:], scalar_first=True)).as_quat()
        frames.append(
            SceneFrame(
                t=(k + 1) * control_dt,
                parents=parents,
                children=children,
                translations=translations,
                rotations=rotations,
            )
        )
    return frames


def replay_scene(task: Task, rep: Replay, delta: np.ndarray) -> tuple[list[SceneShape], list[SceneFrame]]:
    """The shapes and per-step TF frames of a C-engine replay at Δs (what a result bag carries);
    a shape task's geoms at its target shape σ (`delta`'s last values)."""
    if rep.qpos is None:
        raise ValueError("the replay has no qpos (made by an older replay): replay the actions again")
    m = visual_model_at(task, delta) if task.shape else visual_model(task)
    info = scene_info(task, m)
    m.body_pos[info.base_body], m.body_quat[info.base_body] = base_pose(
        info.base_pos0, info.base_quat0, np.asarray(delta, float)
    )
    return scene_shapes(task, m), scene_frames(task, m, rep.qpos, float(m.opt.timestep) * task.substeps)
