"""Franka Kitchen (gymnasium-robotics' D4RL kitchen) as the scene of a task.

The benchmark's model, `kitchen_env_model.xml`, is read from the installed package (nothing is
copied into this repository) and changed in these ways only, to make a scene MJX simulates and
differentiates (`build_spec`):

- The element joints the task does not name are removed (those elements, the kettle among
  them, stay where they are, fixed), and with them the equality constraints that couple them.
- Every geom stops colliding; the only contacts are explicit pairs between the gripper's
  finger pads (their capsules and boxes) and the collision geoms of the task's `contact`
  bodies, and between the fingertips (`TIP_PADS`) and the task's neighbours (every body with a
  collision geom within the scene's `near` of theirs, `neighbours`; not the hand's boxes, which
  are fatter than its mesh and would strike a neighbour the hand misses, unless the scene's
  `guard` pairs them and every pad with the neighbours, and then not the boxes with the element,
  which they would push where the real hand misses it), with the contact
  parameters MuJoCo would mix for that pair of geoms in the benchmark (condim, friction, solref,
  solimp, margin). The arm's links, the counters and the walls are
  visual. Where MJX has no collision function for a pair (box-cylinder) or its gradient is NaN
  (capsule-cylinder), a cylinder of the element becomes a capsule of its radius and half-length
  (a long handle bar), or the box it is inscribed in (a flat knob disc).
- The physics step and the solver's iterations are the task's (`KitchenScene`): MJX runs that
  many one-iteration Newton passes per step, each warm-started from the last (differentiable,
  where MJX's own iteration loop is not), and the C engine the same number of iterations.
- For simulation, every geom that collides with nothing and every body that neither holds a
  kept joint nor carries the base or the robot is removed, with each body's inertia frozen
  first, so the dynamics are those of the full scene (`visual=True` keeps them for drawing).

A kitchen shape task (`shape:`, :mod:`.shape`) edits the benchmark's model by its effects first
(`apply_shape`: the element's collision geoms by their scene names, `{body}_col{i}`, and each
one's visual twin with them), then makes the scene from it: the frozen inertias are those of the
object at σ. The judge applies the same edit to the benchmark's own model, since the real object
has the new shape.

The benchmark's own judge, on its unmodified model, is :mod:`.judge`. No JAX, no ROS.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import mujoco
import numpy as np

from ros_difftransfer.tasks import Task, kitchen_model_path

FINGER_BODIES = ("panda0_leftfinger", "panda0_rightfinger")
#: The body the robot's base (panda0_link0) hangs from: where the benchmark mounts the robot in
#: the kitchen, unnamed in its model and given this name here (a name changes no physics). A
#: kitchen task's Δs moves it: the robot docked at the kitchen with that pose error.
MOUNT = "panda0_mount"
#: The collision meshes of the hand and the wrist (both on panda0_link7), which the scene gives
#: as their oriented bounding boxes.
HAND_MESHES = ("hand_col", "link7_col")
#: The finger geoms that touch a task's neighbours: the first two pairs of pad capsules, at the
#: tip (every pad would cost 10x a light switch rollout here, these 3.4x).
TIP_PADS = (0, 1, 2, 3)
_PAD_TYPES = (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_BOX)


def _name_mount(spec: mujoco.MjSpec) -> None:
    """Name the body the robot's base hangs from `MOUNT`, so that a task file can name it."""
    spec.body("panda0_link0").parent.name = MOUNT


def _collides(g: mujoco.MjsGeom) -> bool:
    return bool(g.contype or g.conaffinity)


def geom_name(body: str, index: int) -> str:
    """The name the scene gives an unnamed collision geom of `body`, the `index`-th geom of the
    benchmark's file: what a kitchen task's shape effects name (`{body}_col{index}`)."""
    return f"{body}_col{index}"


def _twins(index: int) -> list[int]:
    """The visual geoms (colliding with nothing) that draw collision geom `index` of the
    benchmark's file: on its body, of its type, pose and size (the benchmark draws each handle
    part twice), which a shape effect moves with it."""
    m = kitchen_at_rest()
    return [
        j
        for j in range(m.ngeom)
        if j != index
        and not (m.geom_contype[j] or m.geom_conaffinity[j])
        and m.geom_bodyid[j] == m.geom_bodyid[index]
        and m.geom_type[j] == m.geom_type[index]
        and np.allclose(m.geom_pos[j], m.geom_pos[index])
        and np.allclose(m.geom_quat[j], m.geom_quat[index])
        and np.allclose(m.geom_size[j], m.geom_size[index])
    ]


def apply_shape(spec: mujoco.MjSpec, task: Task, sigma: Sequence[float]) -> None:
    """Edit `spec`, the benchmark's file as read (before any geom is removed), by the task's
    shape effects at σ: a geom effect names a collision geom as the scene names it (`geom_name`;
    that geom is given the name here) and also moves its visual twins (`_twins`); a body effect
    names a body. The benchmark's model and the scene made from it (`build_spec`) take the same
    edit, so the judge's object is the scene's."""
    values = np.asarray(sigma, float).reshape(-1)
    if values.shape != (len(task.shape),):
        raise ValueError(f"task {task.name} has {len(task.shape)} shape parameters, got {values.size} values")
    if not np.any(values):
        return
    geoms = list(spec.geoms)
    names = {
        geom_name(g.parent.name, i): i for i, g in enumerate(geoms) if not g.name and g.parent.name and _collides(g)
    }
    names.update({g.name: i for i, g in enumerate(geoms) if g.name})
    for p, value in zip(task.shape, values, strict=True):
        for e in p.effects:
            if e.kind == "body":
                things = [spec.body(e.name)]
            elif e.name in names:
                i = names[e.name]
                geoms[i].name = e.name
                things = [geoms[i]] + [geoms[j] for j in _twins(i)]
            else:
                raise ValueError(f"{task.name}: shape.{p.name}: the kitchen has no geom {e.name!r}")
            for thing in things:
                e.apply(thing, value)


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
        gid = next(
            g for g in range(m.ngeom) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH and m.geom_dataid[g] == mesh
        )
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


@functools.cache
def neighbours(contact: tuple[str, ...], near: float) -> tuple[str, ...]:
    """The bodies, other than the robot's and `contact`, with a collision geom within `near` m
    of one of the `contact` bodies' in the kitchen at rest (`kitchen_at_rest`, Δs = 0); computed
    once per task scene, though every scene build asks for them twice."""
    if near <= 0:
        return ()
    m = kitchen_at_rest()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    colliding = [g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]]
    body = {g: m.body(int(m.geom_bodyid[g])).name for g in colliding}
    mine = [g for g in colliding if body[g] in contact]
    fromto = np.zeros(6)
    found = {
        body[g]
        for g in colliding
        if body[g] not in contact
        and not body[g].startswith("panda0_")
        and any(mujoco.mj_geomDistance(m, d, h, g, near, fromto) < near for h in mine)
    }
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


def build_spec(
    task: Task,
    visual: bool = False,
    *,
    hand_meshes: bool = False,
    true_shapes: bool = False,
    every_contact: bool = False,
    sigma: Sequence[float] | None = None,
) -> mujoco.MjSpec:
    """The task's scene made from the benchmark's model (see the module's docstring), a shape
    task's object at `sigma` (default: the source's, σ = 0); with
    `visual`, every geom and body kept for drawing (the same joints, so a replay's qpos fits).
    `hand_meshes` keeps the hand's collision meshes, `true_shapes` the pairs' cylinders (no
    capsule or box for them), and `every_contact` (with `visual`) every collision of the
    benchmark, with its own geoms, instead of the pairs: changes undone, for `judge_chain`."""
    scene = task.kitchen
    if scene is None:
        raise ValueError(f"task {task.name} has no franka_kitchen scene")
    if every_contact and not visual:
        raise ValueError("every_contact needs visual=True: the stripped scene has lost the other geoms")
    spec = mujoco.MjSpec.from_file(str(kitchen_model_path()))
    _name_mount(spec)
    if sigma is not None:
        apply_shape(spec, task, sigma)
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
            g.name = g.name or geom_name(body, i)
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
            if part.parent.name in scene.contact:
                # with a guard the hand's boxes, fatter than the hand, would push what it misses
                touches = not (scene.guard and pad in hand)
            else:
                touches = scene.guard or (pad not in hand and index[pad.name] in TIP_PADS)
            if touches:
                _pair(spec, pad, part)
    spec.option.timestep = scene.timestep
    spec.option.iterations = scene.iterations
    if every_contact:
        for p in list(spec.pairs):
            spec.delete(p)
        for g, (contype, conaffinity) in zip(spec.geoms, collision, strict=True):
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
        b.mass, b.ipos, b.iquat, b.inertia = (
            float(m.body_mass[i]),
            m.body_ipos[i].copy(),
            m.body_iquat[i].copy(),
            m.body_inertia[i].copy(),
        )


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


@functools.cache
def kitchen_at_rest() -> mujoco.MjModel:
    """The kitchen's asset file compiled as it is, for its geometry at rest: what a robot's map
    of the kitchen holds. The scene's build reads from it which bodies lie near its element; the
    benchmark's unmodified model (`unmodified_model`, from the same file) stands for the real
    world, and only the judge reads that."""
    return mujoco.MjSpec.from_file(str(kitchen_model_path())).compile()


def unmodified_spec() -> mujoco.MjSpec:
    """The benchmark's own model as the package installs it, as a spec, with only the robot's
    mount named (`MOUNT`); for the judge alone (a shape task's real object: `apply_shape`)."""
    spec = mujoco.MjSpec.from_file(str(kitchen_model_path()))
    _name_mount(spec)
    return spec


@functools.cache
def unmodified_model() -> mujoco.MjModel:
    """The benchmark's own model as the package installs it, compiled once per process (the
    judge replays in it), with only the robot's mount named (`MOUNT`): the same model to the
    last bit, its Δs movable."""
    return unmodified_spec().compile()
