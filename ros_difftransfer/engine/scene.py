"""A task's scene in the C engine: its compiled model, the indices a rollout needs, and the facts
that every action sequence of the task carries (control dt, scene hash).

No JAX: the replay, the demonstrations and the ROS nodes use it without compiling anything.
A task's scene is compiled once per process (:func:`load_model` hands each caller its own
copy) and :func:`scene_facts` hashes it once, so labelling the actions of every hop and
replaying every result costs neither an MJCF parse nor a hash; :func:`clear_caches` drops
what the engine compiled, for a process that changes a task's files.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import hashlib
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, TypeVar

import mujoco
import numpy as np

from ros_difftransfer.engine.kitchen_scene import build_spec, neighbours
from ros_difftransfer.tasks import KitchenScene, Task
from ros_difftransfer.tasks.pose import base_pose


class _Cache(Protocol):
    """A functools cache, as far as clearing it goes."""

    def cache_clear(self) -> None: ...


_C = TypeVar("_C", bound=_Cache)

#: The engine's caches keyed by a task (`per_task` adds one); `neighbours` is keyed by a
#: kitchen task's contact bodies.
_PER_TASK: list[_Cache] = [neighbours]


def per_task(cache: _C) -> _C:
    """Marks a functools cache of what the engine made of a task for :func:`clear_caches`: the
    engine modules that import this one mark theirs (this one cannot import them: no circles)."""
    _PER_TASK.append(cache)
    return cache


def clear_caches() -> None:
    """Drop every model, spec-derived map and fact the engine layer keeps per task.

    They are keyed by the Task (its fields, not its files), so a process that changes a task's
    MJCF or mesh files, or registers a task again under a name, must call this, or it goes on
    replaying and labelling with what it compiled before. The process-wide ones that no task
    changes (the installed Franka Kitchen model, the benchmark's rule) and the simulators (the
    sim layer's) stay."""
    for cache in _PER_TASK:
        cache.cache_clear()


@dataclass(frozen=True)
class SceneInfo:
    """Indices into the compiled model that a rollout needs; built once per task."""

    arm_qpos: np.ndarray
    arm_dof: np.ndarray
    object_qpos: int
    object_dof: int
    base_body: int
    base_pos0: np.ndarray
    base_quat0: np.ndarray


def load_model(task: Task) -> mujoco.MjModel:
    """The task's scene compiled by the C engine (the one a replay runs in): its MJCF, or for a
    Franka Kitchen task the simulated scene made from the benchmark's model (compiled once per
    process; each caller gets its own copy, which it may change)."""
    return copy.copy(_compiled(task, visual=False))


def visual_model(task: Task) -> mujoco.MjModel:
    """The task's scene for drawing: the same joints as `load_model`'s (a replay's qpos fits it),
    with every visual geom (a kitchen task's simulated scene keeps only its colliding ones)."""
    return copy.copy(_compiled(task, visual=task.kitchen is not None))


@per_task
@functools.cache
def _compiled(task: Task, visual: bool) -> mujoco.MjModel:
    if task.kitchen is not None:
        return build_spec(task, visual=visual).compile()
    return mujoco.MjModel.from_xml_path(str(task.scene_path))


def move_base(m: mujoco.MjModel, body: int, pos0: np.ndarray, quat0: np.ndarray, delta: np.ndarray) -> None:
    """Move body `body` of `m` (in place) from its source pose (`pos0`, `quat0` w x y z) by Δs,
    as the MJX rollout does: the one way every C-engine model here places a moved object."""
    m.body_pos[body], m.body_quat[body] = base_pose(pos0, quat0, np.asarray(delta, float))


def base_body_problem(m: mujoco.MjModel, name: str) -> str:
    """Why body `name` cannot be the base that Δs moves ('' when it can): it must exist, have no
    joints of its own, and hang from unrotated, fixed bodies, so that moving its `body_pos` by
    Δs translates it in the world frame (REP 103) and rotating `body_quat` turns it in place."""
    try:
        body = m.body(name)
    except KeyError:
        return f"the scene has no body {name!r} (the base that Δs moves)"
    if m.body_jntnum[body.id] != 0:
        return f"body {name!r} has joints of its own: Δs moves a fixed base"
    parent = int(m.body_parentid[body.id])
    while parent > 0:
        if m.body_jntnum[parent] != 0 or not np.allclose(m.body_quat[parent], [1, 0, 0, 0]):
            return (
                f"body {name!r} hangs from {m.body(parent).name!r}, which is rotated or moves: "
                "Δs needs unrotated, fixed parents"
            )
        parent = int(m.body_parentid[parent])
    return ""


def scene_info(task: Task, m: mujoco.MjModel) -> SceneInfo:
    """The SceneInfo of a task's compiled model; ValueError when its base body cannot be moved."""
    arm = [m.joint(n) for n in task.robot.joints]
    obj = m.joint(task.object_joint)
    problem = base_body_problem(m, task.base_body)
    if problem:
        raise ValueError(f"{task.scene}: {problem}")
    body = m.body(task.base_body)
    return SceneInfo(
        arm_qpos=np.array([j.qposadr[0] for j in arm]),
        arm_dof=np.array([j.dofadr[0] for j in arm]),
        object_qpos=int(obj.qposadr[0]),
        object_dof=int(obj.dofadr[0]),
        base_body=int(body.id),
        base_pos0=np.array(m.body_pos[body.id]),
        base_quat0=np.array(m.body_quat[body.id]),
    )


def initial_qpos(task: Task, m: mujoco.MjModel, info: SceneInfo, robot_q0: np.ndarray | None = None) -> np.ndarray:
    """Full qpos at t=0: the robot at home (or `robot_q0`), the object joint at its initial value."""
    q = np.array(m.qpos0)
    q[info.arm_qpos] = task.home if robot_q0 is None else robot_q0
    q[info.object_qpos] = task.from_unit(task.initial)
    return q


@dataclass(frozen=True)
class SceneFacts:
    """What a task's scene fixes for all its action sequences: the control step (its physics
    step times the task's substeps) and the hash of the scene files (recorded with every
    sequence), the actuators' control range, and the object base's source pose in the world
    (position, quaternion w x y z)."""

    control_dt: float
    sha256: str
    ctrl_low: np.ndarray
    ctrl_high: np.ndarray
    base_pos0: np.ndarray
    base_quat0: np.ndarray

    @property
    def base_pose0(self) -> tuple[np.ndarray, np.ndarray]:
        """The object base's source pose in the world: position and quaternion (w, x, y, z)."""
        return self.base_pos0, self.base_quat0


def control_dt(task: Task) -> float:
    """The task's control step: its scene's physics step times its substeps (a kitchen scene's
    step is its task file's, so it is known without building the scene)."""
    step = task.kitchen.timestep if task.kitchen is not None else float(_compiled(task, visual=False).opt.timestep)
    return step * task.substeps


@per_task
@functools.cache
def scene_facts(task: Task) -> SceneFacts:
    """The SceneFacts of `task`, computed on first use and kept for the process."""
    m = _compiled(task, visual=False)
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    base = m.body(task.base_body).id
    return SceneFacts(
        control_dt=control_dt(task),
        sha256=scene_sha256(task),
        ctrl_low=np.array(m.actuator_ctrlrange[:, 0]),
        ctrl_high=np.array(m.actuator_ctrlrange[:, 1]),
        base_pos0=np.array(d.xpos[base]),
        base_quat0=np.array(d.xquat[base]),
    )


def kitchen_terms(scene: KitchenScene) -> dict[str, object]:
    """A kitchen scene's fields that are not at their defaults: what its hash covers, so a field
    added later with a default that keeps today's scenes leaves their hashes (and every recorded
    demonstration) valid."""
    out = {}
    for f in dataclasses.fields(scene):
        value = getattr(scene, f.name)
        if f.default is dataclasses.MISSING or value != f.default:
            out[f.name] = value
    return out


def scene_sha256(task: Task) -> str:
    """Hash of the scene file and every file it includes, so a replay can check its model; a
    kitchen scene's also covers how it is made from the benchmark's model (`kitchen_terms`)."""
    h = hashlib.sha256()
    if task.kitchen is not None:
        h.update(repr((kitchen_terms(task.kitchen), task.base_body, task.robot.joints)).encode())
    pending = [task.scene_path]
    seen: set[Path] = set()
    while pending:
        path = pending.pop(0)
        if path in seen:
            continue
        seen.add(path)
        text = path.read_bytes()
        h.update(path.name.encode() + b"\0" + text)
        pending += [(path.parent / inc.decode()).resolve() for inc in re.findall(rb'<include\s+file="([^"]+)"', text)]
    return h.hexdigest()
