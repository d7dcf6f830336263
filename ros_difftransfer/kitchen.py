"""Franka Kitchen (gymnasium-robotics' D4RL kitchen) as the scene of a task, and its own judge.

The benchmark's model, `kitchen_env_model.xml`, is read from the installed package (nothing is
copied into this repository) and changed in these ways only, to make a scene MJX simulates and
differentiates (`build_spec`):

- The element joints the task does not name are removed (those elements, the kettle among
  them, stay where they are, fixed), and with them the equality constraints that couple them.
- Every geom stops colliding; the only contacts are explicit pairs between the gripper's
  finger pads (their capsules and boxes) and the collision geoms of the task's `contact`
  bodies, and between the fingertips (`TIP_PADS`) and the task's neighbours (every body with a
  collision geom within the scene's `near` of theirs, `neighbours`; not the hand's boxes, which
  are fatter than its mesh and would strike a neighbour the hand misses), with the contact parameters MuJoCo would mix for that pair of geoms in the benchmark
  (condim, friction, solref, solimp, margin). The arm's links, the counters and the walls are
  visual. Where MJX has no collision function for a pair (box-cylinder) or its gradient is NaN
  (capsule-cylinder), a cylinder of the element becomes a capsule of its radius and half-length
  (a long handle bar), or the box it is inscribed in (a flat knob disc).
- The physics step and the solver's iterations are the task's (`KitchenScene`): MJX runs that
  many one-iteration Newton passes per step, each warm-started from the last (differentiable,
  where MJX's own iteration loop is not), and the C engine the same number of iterations.
- For simulation, every geom that collides with nothing and every body that neither holds a
  kept joint nor carries the base or the robot is removed, with each body's inertia frozen
  first, so the dynamics are those of the full scene (`visual=True` keeps them for drawing).

The benchmark's judge (`judge`) replays actions in the *unmodified* model (its full collision
set, its 2 ms step, 100 solver iterations; the task's base body moved by Δs) and applies the
benchmark's own rule, read from the package: an element is done when its joint state is within
`BONUS_THRESH` of `OBS_ELEMENT_GOALS[element]`. No JAX, no ROS.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import functools
import importlib.util
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from ros_difftransfer.pose import base_pose
from ros_difftransfer.tasks import Task

PACKAGE = "gymnasium_robotics"
MODEL = Path("envs", "assets", "kitchen_franka", "kitchen_assets", "kitchen_env_model.xml")
FINGER_BODIES = ("panda0_leftfinger", "panda0_rightfinger")
#: The collision meshes of the hand and the wrist (both on panda0_link7), which the scene gives
#: as their oriented bounding boxes.
HAND_MESHES = ("hand_col", "link7_col")
#: The finger geoms that touch a task's neighbours: the first two pairs of pad capsules, at the
#: tip (every pad would cost 10x a light switch rollout here, these 3.4x).
TIP_PADS = (0, 1, 2, 3)
_PAD_TYPES = (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_BOX)


def model_path() -> Path:
    """The installed benchmark's `kitchen_env_model.xml` (found without importing gymnasium)."""
    spec = importlib.util.find_spec(PACKAGE)
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError(f"Franka Kitchen's assets need the {PACKAGE} package: pip install gymnasium-robotics==1.4.2")
    path = Path(next(iter(spec.submodule_search_locations))) / MODEL
    if not path.is_file():
        raise FileNotFoundError(f"{PACKAGE} is installed but has no {MODEL}")
    return path


def _collides(g: mujoco.MjsGeom) -> bool:
    return bool(g.contype or g.conaffinity)


def _primitive(g: mujoco.MjsGeom) -> None:
    """A cylinder as MJX can collide and differentiate it: a capsule of its radius and
    half-length when it is long (a handle bar), else the box it is inscribed in (a flat disc:
    what the disc stops, the box stops too; a smaller box let the fingertips past a knob's
    flange to the wall behind it, which the benchmark's disc keeps them off)."""
    if g.type != mujoco.mjtGeom.mjGEOM_CYLINDER:
        return
    radius, half = float(g.size[0]), float(g.size[1])
    if half >= radius:
        g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
    else:
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = [radius, radius, half]


def _hand_boxes(spec: mujoco.MjSpec) -> list[mujoco.MjsGeom]:
    """The hand's and the wrist's collision meshes as their oriented bounding boxes, which MJX
    collides cheaply (one mesh pair cost more than the rest of a rollout here), named after the
    meshes."""
    m = spec.compile()
    boxes = []
    for name in HAND_MESHES:
        mesh = m.mesh(name).id
        gid = next(g for g in range(m.ngeom) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH and m.geom_dataid[g] == mesh)
        geom = next(g for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH and g.meshname == name)
        geom.name, geom.type, geom.meshname = name, mujoco.mjtGeom.mjGEOM_BOX, ""
        geom.size, geom.pos, geom.quat = m.geom_size[gid].copy(), m.geom_pos[gid].copy(), m.geom_quat[gid].copy()
        boxes.append(geom)
    return boxes


def _hand_meshes(spec: mujoco.MjSpec) -> list[mujoco.MjsGeom]:
    """The hand's and the wrist's collision meshes as the benchmark has them, named after them."""
    geoms = [g for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH and g.meshname in HAND_MESHES]
    for g in geoms:
        g.name = g.meshname
    return geoms


def _pair(spec: mujoco.MjSpec, g1: mujoco.MjsGeom, g2: mujoco.MjsGeom) -> None:
    """An explicit contact pair with the parameters MuJoCo mixes for two colliding geoms."""
    p = spec.add_pair(geomname1=g1.name, geomname2=g2.name)
    p.condim = max(g1.condim, g2.condim)
    f = np.maximum(g1.friction, g2.friction)
    p.friction = [f[0], f[0], f[1], f[2], f[2]]
    p.margin, p.gap = max(g1.margin, g2.margin), max(g1.gap, g2.gap)
    if mujoco.mjtGeom.mjGEOM_MESH in (g1.type, g2.type):  # MJX has no margin for meshes
        p.margin = p.gap = 0.0
    w1, w2 = g1.solmix, g2.solmix
    mix = 0.5 if w1 + w2 <= 0 else w1 / (w1 + w2)
    p.solref = mix * np.asarray(g1.solref) + (1 - mix) * np.asarray(g2.solref)
    p.solimp = mix * np.asarray(g1.solimp) + (1 - mix) * np.asarray(g2.solimp)


@functools.lru_cache(maxsize=None)
def neighbours(contact: tuple[str, ...], near: float) -> tuple[str, ...]:
    """The bodies, other than the robot's and `contact`, with a collision geom within `near` m
    of one of the `contact` bodies' in the benchmark's model (as it stands, Δs = 0); computed
    once per task scene, though every scene build asks for them twice."""
    if near <= 0:
        return ()
    m = _benchmark_model()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    colliding = [g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]]
    body = {g: m.body(int(m.geom_bodyid[g])).name for g in colliding}
    mine = [g for g in colliding if body[g] in contact]
    fromto = np.zeros(6)
    found = {body[g] for g in colliding
             if body[g] not in contact and not body[g].startswith("panda0_")
             and any(mujoco.mj_geomDistance(m, d, h, g, near, fromto) < near for h in mine)}
    return tuple(sorted(found))


def contact_bodies(task: Task) -> tuple[str, ...]:
    """The bodies whose collision geoms the finger pads touch in the task's scene: its
    `contact` bodies and their `neighbours`."""
    if task.kitchen is None:
        raise ValueError(f"task {task.name} has no franka_kitchen scene")
    return task.kitchen.contact + neighbours(task.kitchen.contact, task.kitchen.near)


def _keep_bodies(spec: mujoco.MjSpec, task: Task) -> set[str]:
    """Bodies the simulation needs: those holding the robot's or a kept joint, the base, the
    bodies the pads touch, their subtrees and their ancestors."""
    anchors = {spec.joint(j).parent.name for j in (*task.robot.joints, *task.kitchen.joints)}  # type: ignore[union-attr]
    anchors.add(task.base_body)
    anchors.update(contact_bodies(task))

    def chain(b: mujoco.MjsBody) -> list[str]:
        names = []
        while b.name != "world":
            names.append(b.name)
            b = b.parent
        return names

    keep: set[str] = set()
    for body in spec.bodies:
        names = chain(body)
        if anchors & set(names):
            keep.update(names)
    return keep


def build_spec(task: Task, visual: bool = False, *, hand_meshes: bool = False, true_shapes: bool = False,
               every_contact: bool = False) -> mujoco.MjSpec:
    """The task's scene made from the benchmark's model (see the module's docstring); with
    `visual`, every geom and body kept for drawing (the same joints, so a replay's qpos fits).
    `hand_meshes` keeps the hand's collision meshes, `true_shapes` the pairs' cylinders (no
    capsule or box for them), and `every_contact` (with `visual`) every collision of the
    benchmark, with its own geoms, instead of the pairs: changes undone, for `judge_chain`."""
    scene = task.kitchen
    if scene is None:
        raise ValueError(f"task {task.name} has no franka_kitchen scene")
    if every_contact and not visual:
        raise ValueError("every_contact needs visual=True: the stripped scene has lost the other geoms")
    spec = mujoco.MjSpec.from_file(str(model_path()))
    collision = [(g.contype, g.conaffinity) for g in spec.geoms]
    for k, b in enumerate(spec.bodies):
        if not b.name:
            b.name = f"_body{k}"
    _freeze_inertia(spec)
    keep_joints = set(task.robot.joints) | set(scene.joints)
    unknown = keep_joints - {j.name for j in spec.joints}
    if unknown:
        raise ValueError(f"{task.name}: the kitchen has no joints {', '.join(sorted(unknown))}")
    for e in list(spec.equalities):
        spec.delete(e)
    for j in list(spec.joints):
        if j.name not in keep_joints:
            spec.delete(j)
    for key in list(spec.keys):
        spec.delete(key)
    contact = set(contact_bodies(task))
    hand = _hand_meshes(spec) if hand_meshes else _hand_boxes(spec)
    pads, parts = list(hand), []
    count = dict.fromkeys(FINGER_BODIES, 0)
    index: dict[str, int] = {}
    for i, g in enumerate(spec.geoms):
        body = g.parent.name
        if g.name not in HAND_MESHES and _collides(g) and (body in FINGER_BODIES or body in contact):
            g.name = g.name or f"{body}_col{i}"
            if body in FINGER_BODIES:
                if g.type in _PAD_TYPES and (not scene.pads or count[body] in scene.pads):
                    pads.append(g)
                    index[g.name] = count[body]
                count[body] += 1
            elif body in contact:
                if not (every_contact or true_shapes):
                    _primitive(g)
                parts.append(g)
        g.contype, g.conaffinity = 0, 0
    missing = contact - {g.parent.name for g in parts}
    if missing:
        raise ValueError(f"{task.name}: bodies {', '.join(sorted(missing))} have no collision geoms to touch")
    for pad in pads:
        for part in parts:
            if part.parent.name not in scene.contact and (pad in hand or index[pad.name] not in TIP_PADS):
                continue
            _pair(spec, pad, part)
    spec.option.timestep = scene.timestep
    spec.option.iterations = scene.iterations
    if every_contact:
        for p in list(spec.pairs):
            spec.delete(p)
        for g, (contype, conaffinity) in zip(spec.geoms, collision):
            g.contype, g.conaffinity = contype, conaffinity
    if not visual:
        _strip(spec, task)
    return spec


def _freeze_inertia(spec: mujoco.MjSpec) -> None:
    """Each body's mass and inertia as the benchmark's model computes them from its geoms, made
    explicit, so that changing or removing geoms leaves the dynamics as they were."""
    m = spec.compile()
    for b in spec.bodies:
        if b.name == "world":
            continue
        i = m.body(b.name).id
        b.explicitinertial = True
        b.mass, b.ipos, b.iquat, b.inertia = (float(m.body_mass[i]), m.body_ipos[i].copy(), m.body_iquat[i].copy(),
                                              m.body_inertia[i].copy())


def _strip(spec: mujoco.MjSpec, task: Task) -> None:
    """Remove what the simulation never touches (each body's inertia is already explicit)."""
    paired = {name for p in spec.pairs for name in (p.geomname1, p.geomname2)}
    for g in list(spec.geoms):
        if g.name not in paired:
            spec.delete(g)
    keep = _keep_bodies(spec, task) | {"world"}
    for b in [b for b in spec.bodies if b.name not in keep and b.parent.name in keep]:
        spec.delete(b)
    used = {g.meshname for g in spec.geoms}
    for mesh in [mesh for mesh in spec.meshes if mesh.name not in used]:
        spec.delete(mesh)


# --------------------------------------------------------------------------- the benchmark's judge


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


@functools.lru_cache(maxsize=1)
def benchmark_rule() -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], float]:
    """OBS_ELEMENT_INDICES, OBS_ELEMENT_GOALS and BONUS_THRESH, from the installed package (its
    import prints a notice on stdout, which is a CLI's JSON: it is kept off it)."""
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        from gymnasium_robotics.envs.franka_kitchen import kitchen_env

    return (dict(kitchen_env.OBS_ELEMENT_INDICES), dict(kitchen_env.OBS_ELEMENT_GOALS), float(kitchen_env.BONUS_THRESH))


@functools.lru_cache(maxsize=1)
def _benchmark_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(model_path()))


def _moved(m: mujoco.MjModel, task: Task, delta: np.ndarray) -> mujoco.MjModel:
    """A copy of `m` with the task's base body moved by Δs."""
    m = copy.copy(m)
    b = m.body(task.base_body).id
    m.body_pos[b], m.body_quat[b] = base_pose(np.array(m.body_pos[b]), np.array(m.body_quat[b]), np.asarray(delta, float))
    return m


def benchmark_model(task: Task, delta: np.ndarray) -> mujoco.MjModel:
    """The benchmark's unmodified model with the task's base body moved by Δs."""
    return _moved(_benchmark_model(), task, delta)


def _element_state(m: mujoco.MjModel, d: mujoco.MjData, element: str) -> np.ndarray:
    """The benchmark's observation of `element` in any model with its joints (read by name)."""
    indices, _, _ = benchmark_rule()
    full = _benchmark_model()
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


def _verdict(task: Task, m: mujoco.MjModel, actions: np.ndarray, control_dt: float,
             robot_q0: np.ndarray | None) -> Verdict:
    """Replay `actions` in `m` (its base body already moved by Δs), each held for `control_dt`,
    and judge the end by the benchmark's rule."""
    if task.benchmark is None:
        raise ValueError(f"task {task.name} has no benchmark check")
    _, goals, threshold = benchmark_rule()
    if task.benchmark not in goals:
        raise ValueError(f"{task.name}: the benchmark has no element {task.benchmark!r} (its elements: "
                         f"{', '.join(goals)})")
    substeps = control_dt / m.opt.timestep
    if abs(substeps - round(substeps)) > 1e-6 or round(substeps) < 1:
        raise ValueError(f"{task.name}: the control step {control_dt} s is not a whole number of the model's "
                         f"{m.opt.timestep} s steps")
    d = mujoco.MjData(m)
    d.qpos[[m.joint(j).qposadr[0] for j in task.robot.joints]] = task.home if robot_q0 is None else robot_q0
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


def judge(task: Task, actions: np.ndarray, delta: np.ndarray, control_dt: float,
          robot_q0: np.ndarray | None = None) -> Verdict:
    """Replay `actions` (T, 9) at Δs in the benchmark's own model, each held for `control_dt`
    (a whole number of its physics steps), and judge the end by the benchmark's rule."""
    return _verdict(task, benchmark_model(task, delta), actions, control_dt, robot_q0)


#: `judge_chain`'s stages: the scene, then the scene's changes undone one at a time, in the
#: order that ends at the benchmark's own model.
CHAIN = ("scene", "benchmark step", "hand meshes", "true shapes", "every contact", "benchmark")


@functools.lru_cache(maxsize=8)
def _chain_models(task: Task) -> dict[str, mujoco.MjModel]:
    """`judge_chain`'s models before the benchmark's, at Δs = 0, compiled once per task."""
    if task.kitchen is None:
        raise ValueError(f"task {task.name} has no franka_kitchen scene")
    bench = _benchmark_model()
    fine = dataclasses.replace(task, kitchen=dataclasses.replace(task.kitchen, timestep=float(bench.opt.timestep),
                                                                 iterations=int(bench.opt.iterations)))
    return {"scene": build_spec(task, visual=True).compile(),
            "benchmark step": build_spec(fine, visual=True).compile(),
            "hand meshes": build_spec(fine, visual=True, hand_meshes=True).compile(),
            "true shapes": build_spec(fine, visual=True, hand_meshes=True, true_shapes=True).compile(),
            "every contact": build_spec(fine, visual=True, hand_meshes=True, every_contact=True).compile()}


def judge_chain(task: Task, actions: np.ndarray, delta: np.ndarray, control_dt: float) -> dict[str, dict[str, Any]]:
    """Why the two judges part, measured: the benchmark's rule applied to replays (C MuJoCo) of
    `actions` in the scene, in the scene at the benchmark's physics step and solver iterations,
    with the hand's meshes for its boxes, with the element's and neighbours' own cylinders in
    the pairs, with every collision of the benchmark for the pairs, and in the benchmark's model.
    Between two stages exactly one change is undone, so the first stage whose verdict is the
    benchmark's names the change that decides it."""
    out = {}
    for stage, m in _chain_models(task).items():
        v = _verdict(task, _moved(m, task, delta), actions, control_dt, None)
        out[stage] = {"success": v.success, "distance": v.distance, "touched": list(v.touched)}
    v = judge(task, actions, delta, control_dt)
    out["benchmark"] = {"success": v.success, "distance": v.distance, "touched": list(v.touched)}
    return out


#: What each stage of `CHAIN` undoes, as `deciding_change` names it ("rule": the scene's own
#: replay already gives the benchmark's verdict under the benchmark's rule).
CHANGES = {"scene": "rule", "benchmark step": "benchmark step", "hand meshes": "hand meshes",
           "true shapes": "true shapes", "every contact": "every contact", "benchmark": "other joints"}


def deciding_change(chain: dict[str, dict[str, Any]], own_success: bool) -> str | None:
    """The change that makes the benchmark's verdict differ from the project's (None when they
    agree): that of the first stage of `CHAIN` whose verdict is the benchmark's (`CHANGES`). A
    chain recorded before a stage existed skips it: its next stage names the changes of both."""
    final = chain["benchmark"]["success"]
    if final == own_success:
        return None
    return CHANGES[next(stage for stage in CHAIN if stage in chain and chain[stage]["success"] == final)]


# --------------------------------------------------------------------------- bounds by reachability


def reach_problem(task: Task, delta: np.ndarray) -> str:
    """Why the robot cannot reach the task's handle at Δs ('' when it can): its start posture
    must touch nothing in the benchmark's full model, and the demonstration's IK must put the
    gripper within 3 mm of its grasp schedule until the fingers have closed on the handle
    (`demos.grasp_ik`). Whether the rest of the motion can be done is the transfer's question."""
    from ros_difftransfer.demos import grasp_ik

    m = benchmark_model(task, delta)
    d = mujoco.MjData(m)
    d.qpos[[m.joint(j).qposadr[0] for j in task.robot.joints]] = task.home
    mujoco.mj_forward(m, d)
    robot = {b for b in range(m.nbody) if m.body(b).name.startswith("panda0_")}
    for c in d.contact[: d.ncon]:
        bodies = {int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])}
        if bodies & robot and c.dist < 0:
            names = sorted(m.body(b).name for b in bodies)
            return f"the start posture touches {names[0]} and {names[1]}"
    _, err = grasp_ik(task, delta, task.grasp.close if task.grasp else None)
    return f"the gripper misses the handle by {1000 * err:.0f} mm" if err > 3e-3 else ""


#: The box a kitchen task's bounds are a fraction of: 5 cm, 5 cm, 3 cm, 5°, 5°, 10°.
REACH_HALF = np.array([0.05, 0.05, 0.03, np.radians(5), np.radians(5), np.radians(10)])
REACH_FACTORS = (1.0, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1)


def corners(low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """The 64 corners (64, 6) of a box of Δs."""
    return np.array([[high[k] if (i >> k) & 1 else low[k] for k in range(6)] for i in range(64)])


def reach_bounds(task: Task, half: np.ndarray = REACH_HALF, factors: tuple[float, ...] = REACH_FACTORS,
                 report: Any = None) -> float:
    """The largest of `factors` f for which the robot can reach the handle (`reach_problem`) at
    Δs = 0 and every corner of the box ±f·half: how the kitchen tasks' bounds were chosen (0 if
    none). `report(f, corner, problem)` sees each corner that fails."""
    if reach_problem(task, np.zeros(6)):
        return 0.0
    for f in factors:
        failed = False
        for c in corners(-f * half, f * half):
            problem = reach_problem(task, c)
            if problem:
                failed = True
                if report is None:
                    break
                report(f, c, problem)
        if not failed:
            return f
    return 0.0
