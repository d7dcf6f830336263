"""Franka Kitchen's own judge: a replay in the benchmark's *unmodified* model, judged by its rule.

`judge` replays actions in the unmodified model (its full collision set, its 2 ms step, 100
solver iterations; the task's base body moved by Δs) and applies the benchmark's own rule, read
from the package: an element is done when its joint state is within `BONUS_THRESH` of
`OBS_ELEMENT_GOALS[element]`. This model stands for the real world: only the judge reads it,
never an optimiser. A shape task's object at σ is the benchmark's model with the same shape
edit as the scene's (`kitchen_scene.apply_shape`): the real object has the new shape.
`judge_chain` measures why the scene's judge and the benchmark's part. No JAX, no ROS.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import functools
import io
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from ros_difftransfer.engine.controller import executed, start_posture
from ros_difftransfer.engine.kitchen_scene import apply_shape, build_spec, unmodified_model, unmodified_spec
from ros_difftransfer.engine.scene import move_base, per_task
from ros_difftransfer.engine.shape import sigma_of
from ros_difftransfer.tasks import Task


@dataclass(frozen=True)
class Verdict:
    """The benchmark's judgement of a replay: the element's joint state at the end, its distance
    to the benchmark's goal, and whether that is below the benchmark's threshold; and the bodies
    the robot struck on the way (`touched`)."""

    element: str
    state: np.ndarray
    goal: np.ndarray
    distance: float
    success: bool
    threshold: float
    touched: tuple[str, ...] = ()


@functools.cache
def benchmark_rule() -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], float]:
    """OBS_ELEMENT_INDICES, OBS_ELEMENT_GOALS and BONUS_THRESH, from the installed package (its
    import prints a notice on stdout, which is a CLI's JSON: it is kept off it)."""
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        from gymnasium_robotics.envs.franka_kitchen import kitchen_env

    return (dict(kitchen_env.OBS_ELEMENT_INDICES), dict(kitchen_env.OBS_ELEMENT_GOALS), float(kitchen_env.BONUS_THRESH))


def _moved(m: mujoco.MjModel, task: Task, delta: np.ndarray) -> mujoco.MjModel:
    """A copy of `m` with the task's base body moved by Δs (a task point's first six values)."""
    m = copy.copy(m)
    b = m.body(task.base_body).id
    move_base(m, b, np.array(m.body_pos[b]), np.array(m.body_quat[b]), np.asarray(delta, float).reshape(-1)[:6])
    return m


def benchmark_model(task: Task, delta: np.ndarray) -> mujoco.MjModel:
    """The benchmark's unmodified model with the task's base body moved by Δs; at a shape task's
    point (Δs, then σ) its object at σ (`kitchen_scene.apply_shape`), the rest unmodified."""
    sigma = sigma_of(task, delta)
    return _moved(_benchmark_at(task, sigma) if any(sigma) else unmodified_model(), task, delta)


@per_task
@functools.lru_cache(maxsize=16)
def _benchmark_at(task: Task, sigma: tuple[float, ...]) -> mujoco.MjModel:
    """The benchmark's model with the task's object at shape σ, compiled once per task and σ."""
    spec = unmodified_spec()
    apply_shape(spec, task, sigma)
    return spec.compile()


def _element_state(m: mujoco.MjModel, d: mujoco.MjData, element: str) -> np.ndarray:
    """The benchmark's observation of `element` in any model with its joints (read by name)."""
    indices, _, _ = benchmark_rule()
    full = unmodified_model()
    names = [full.joint(int(np.flatnonzero(full.jnt_qposadr == i)[0])).name for i in indices[element]]
    return np.array([_joint_value(m, d, full, n) for n in names])


def _joint_value(m: mujoco.MjModel, d: mujoco.MjData, full: mujoco.MjModel, name: str) -> float:
    """A joint's position in `m`, or, for one the scene removed, the value the benchmark's linear
    joint equality gives it from its partner (the light's lamp follows its switch)."""
    if name in {m.joint(j).name for j in range(m.njnt)}:
        return float(d.qpos[m.joint(name).qposadr[0]])
    for e in range(full.neq):
        if full.eq_type[e] != mujoco.mjtEq.mjEQ_JOINT:
            continue
        one, two = full.joint(int(full.eq_obj1id[e])).name, full.joint(int(full.eq_obj2id[e])).name
        c0, c1 = float(full.eq_data[e][0]), float(full.eq_data[e][1])
        if name == two and c1 != 0.0:
            return (_joint_value(m, d, full, one) - c0) / c1
        if name == one:
            return c0 + c1 * _joint_value(m, d, full, two)
    raise ValueError(f"the scene has no joint {name} and the benchmark couples it to none")


def judge_in(
    task: Task, m: mujoco.MjModel, actions: np.ndarray, control_dt: float, robot_q0: np.ndarray | None = None
) -> Verdict:
    """Replay `actions`, already as the robot's controller runs them (`controller.executed`), in
    `m` (the benchmark's model or another, e.g. a perturbed one, its base body already moved by
    Δs), each held for `control_dt` (a whole number of its steps), and judge the end by the
    benchmark's rule."""
    if task.benchmark is None:
        raise ValueError(f"task {task.name} has no benchmark check")
    _, goals, threshold = benchmark_rule()
    if task.benchmark not in goals:
        raise ValueError(
            f"{task.name}: the benchmark has no element {task.benchmark!r} (its elements: {', '.join(goals)})"
        )
    substeps = control_dt / m.opt.timestep
    if abs(substeps - round(substeps)) > 1e-6 or round(substeps) < 1:
        raise ValueError(
            f"{task.name}: the control step {control_dt} s is not a whole number of the model's "
            f"{m.opt.timestep} s steps"
        )
    d = mujoco.MjData(m)
    d.qpos[[m.joint(j).qposadr[0] for j in task.robot.joints]] = start_posture(task, robot_q0)
    actions = np.asarray(actions, float)
    d.ctrl[:] = actions[0]
    mujoco.mj_forward(m, d)
    robot, mine = _body_roles(task, m)
    touched: dict[int, None] = {}
    for a in actions:
        d.ctrl[:] = a
        for _ in range(int(round(substeps))):
            mujoco.mj_step(m, d)
            touched.update(dict.fromkeys(_struck(m, d, robot, mine)))
    state = _element_state(m, d, task.benchmark)
    goal = np.asarray(goals[task.benchmark], float)
    distance = float(np.linalg.norm(state - goal))
    names = tuple(m.body(b).name or f"body {b}" for b in touched)
    return Verdict(task.benchmark, state, goal, distance, distance < threshold, threshold, names)


def _body_roles(task: Task, m: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """Per body of `m`: whether it is the robot's, and whether it is one of the task's contact
    bodies (those the robot is meant to touch)."""
    names = [m.body(b).name for b in range(m.nbody)]
    contact = set(task.kitchen.contact) if task.kitchen else set()
    return np.array([n.startswith("panda0_") for n in names]), np.array([n in contact for n in names])


def _struck(m: mujoco.MjModel, d: mujoco.MjData, robot: np.ndarray, mine: np.ndarray) -> list[int]:
    """The bodies, other than the robot's and the task's contact bodies (`_body_roles`), that
    the robot penetrates now: where a replay's hand strikes a neighbour (a light switch above a
    knob). Read from the contact arrays at once: the judge asks after every physics step."""
    contact = d.contact
    pen = contact.dist[: d.ncon] < 0
    bodies = m.geom_bodyid[contact.geom[: d.ncon][pen]]  # (k, 2)
    if not len(bodies):
        return []
    is_robot = robot[bodies]
    one = is_robot[:, 0] != is_robot[:, 1]
    other = np.where(is_robot[one, 0], bodies[one, 1], bodies[one, 0])
    return [int(b) for b in other if not mine[b]]


def judge(
    task: Task, actions: np.ndarray, delta: np.ndarray, control_dt: float, robot_q0: np.ndarray | None = None
) -> Verdict:
    """Replay `actions` (T, 9) at Δs in the benchmark's own model as the robot's controller runs
    them, each held for `control_dt` (a whole number of its physics steps), and judge the end by
    the benchmark's rule."""
    return judge_in(task, benchmark_model(task, delta), executed(task, actions, robot_q0), control_dt, robot_q0)


#: `judge_chain`'s stages: the scene, then the scene's changes undone one at a time, in the
#: order that ends at the benchmark's own model.
CHAIN = ("scene", "solver iterations", "benchmark step", "hand meshes", "true shapes", "every contact", "benchmark")


@per_task
@functools.lru_cache(maxsize=8)
def _chain_models(task: Task, sigma: tuple[float, ...] = ()) -> dict[str, mujoco.MjModel]:
    """`judge_chain`'s models before the benchmark's, at Δs = 0 and a shape task's σ (empty: the
    source shape), compiled once per task and σ."""
    if task.kitchen is None:
        raise ValueError(f"task {task.name} has no franka_kitchen scene")
    bench = unmodified_model()
    solver = dataclasses.replace(task, kitchen=dataclasses.replace(task.kitchen, iterations=int(bench.opt.iterations)))
    fine = dataclasses.replace(task, kitchen=dataclasses.replace(solver.kitchen, timestep=float(bench.opt.timestep)))
    shape = sigma if any(sigma) else None
    return {
        "scene": build_spec(task, visual=True, sigma=shape).compile(),
        "solver iterations": build_spec(solver, visual=True, sigma=shape).compile(),
        "benchmark step": build_spec(fine, visual=True, sigma=shape).compile(),
        "hand meshes": build_spec(fine, visual=True, hand_meshes=True, sigma=shape).compile(),
        "true shapes": build_spec(fine, visual=True, hand_meshes=True, true_shapes=True, sigma=shape).compile(),
        "every contact": build_spec(fine, visual=True, hand_meshes=True, every_contact=True, sigma=shape).compile(),
    }


def judge_chain(task: Task, actions: np.ndarray, delta: np.ndarray, control_dt: float) -> dict[str, dict[str, Any]]:
    """Why the two judges part, measured: the benchmark's rule applied to replays (C MuJoCo) of
    `actions` in the scene, in the scene with the benchmark's solver iterations, then also at its
    physics step, with the hand's meshes for its boxes, with the element's and neighbours' own cylinders in
    the pairs, with every collision of the benchmark for the pairs, and in the benchmark's model.
    Between two stages exactly one change is undone, so the first stage whose verdict is the
    benchmark's names the change that decides it. `delta` is Δs or a shape task's task point
    (Δs, then σ): every stage's object is at σ."""
    commanded = executed(task, actions)
    sigma = sigma_of(task, delta)
    chain = _chain_models(task, sigma) if any(sigma) else _chain_models(task)
    models = {stage: _moved(m, task, delta) for stage, m in chain.items()}
    out = {}
    for stage, m in (models | {"benchmark": benchmark_model(task, delta)}).items():
        v = judge_in(task, m, commanded, control_dt)
        out[stage] = {"success": v.success, "distance": v.distance, "touched": list(v.touched)}
    return out


#: What each stage of `CHAIN` undoes, as `deciding_change` names it ("rule": the scene's own
#: replay already gives the benchmark's verdict under the benchmark's rule).
CHANGES = {
    "scene": "rule",
    "solver iterations": "solver iterations",
    "benchmark step": "benchmark step",
    "hand meshes": "hand meshes",
    "true shapes": "true shapes",
    "every contact": "every contact",
    "benchmark": "other joints",
}


def deciding_change(chain: dict[str, dict[str, Any]], own_success: bool) -> str | None:
    """The change that makes the benchmark's verdict differ from the project's (None when they
    agree): that of the first stage of `CHAIN` whose verdict is the benchmark's (`CHANGES`). A
    chain recorded before a stage existed skips it: its next stage names the changes of both."""
    final = chain["benchmark"]["success"]
    if final == own_success:
        return None
    return CHANGES[next(stage for stage in CHAIN if stage in chain and chain[stage]["success"] == final)]
