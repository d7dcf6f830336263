"""A task's scene in the C engine: its compiled model, the indices a rollout needs, and the facts
that every action sequence of the task carries (control dt, scene hash).

No JAX: the replay, the demonstrations and the ROS nodes use it without compiling anything.
:func:`scene_facts` parses and hashes a task's scene once per process, so labelling the
actions of every hop costs neither an MJCF parse nor a hash.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import mujoco
import numpy as np

from ros_difftransfer.tasks import ROBOT_HOME, ROBOT_JOINTS, Task, get_task, scene_sha256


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
    """The task's MJCF compiled by the C engine (the one `verify` replays in)."""
    return mujoco.MjModel.from_xml_path(str(task.scene_path))


def scene_info(task: Task, m: mujoco.MjModel) -> SceneInfo:
    """The SceneInfo of a task's compiled model; ValueError when its object base cannot be moved."""
    arm = [m.joint(n) for n in ROBOT_JOINTS]
    obj = m.joint(task.object_joint)
    body = m.body("object_base")
    if m.body_parentid[body.id] != 0 or m.body_jntnum[body.id] != 0:
        raise ValueError(f"{task.scene}: body 'object_base' must be a child of the world without joints")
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
    q[info.arm_qpos] = ROBOT_HOME if robot_q0 is None else robot_q0
    q[info.object_qpos] = task.from_unit(task.initial)
    return q


@dataclass(frozen=True)
class SceneFacts:
    """What a task's scene fixes for all its action sequences: the control step and the hash
    of the scene files (recorded with every sequence), and the actuators' control range."""

    control_dt: float
    sha256: str
    ctrl_low: np.ndarray
    ctrl_high: np.ndarray


@functools.lru_cache(maxsize=None)
def scene_facts(name: str) -> SceneFacts:
    """The SceneFacts of task `name`, computed on first use and kept for the process."""
    task = get_task(name)
    m = load_model(task)
    return SceneFacts(control_dt=float(m.opt.timestep), sha256=scene_sha256(task),
                      ctrl_low=np.array(m.actuator_ctrlrange[:, 0]), ctrl_high=np.array(m.actuator_ctrlrange[:, 1]))
