"""A task's object at another shape σ: the C MuJoCo model compiled exactly, and the affine map
that the MJX rollout applies to its traced model.

The exact model (:func:`shape_model`) edits the scene's spec by the task's shape effects and
compiles it, so the masses, centres of mass and inertias follow the geometry as MuJoCo's
compiler computes them from the geoms; the replay that judges a run at σ uses it.

The MJX rollout cannot compile a model per sub-task, so it takes the model's fields as an affine
function of σ (:func:`shape_map`): fields(σ) = fields(0) + Σ_i σ_i · slope_i. The geometry
slopes (geom and body `pos`, geom `size`) are the effects themselves, exact everywhere; every
other field that the compiler derives from the geometry (mass, centre of mass, inertia, bounding
radius and box) gets the slope of its change between the source and the model compiled at that
parameter's bound: exact at the source and on each parameter's axis at its bound, linear in
between (an intermediate object may be physically odd, as the paper's virtual objects are;
source and target are judged in exact models). A body's principal inertia (moments and frame)
goes linearly from the source's to the bound's, the bound's frame chosen nearest the source's
(axes matched in order and sign); the traced model normalises the frame's quaternion, so the
inertia is exact at the bound too, as the tensor MuJoCo computes.

A Franka Kitchen task's scene at σ is made by `kitchen_scene.build_spec` from the benchmark's
model edited by the effects (`kitchen_scene.apply_shape`), so its frozen inertias are the
object's at σ; the benchmark's judge edits its own model the same way (:mod:`.judge`).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import itertools
from dataclasses import dataclass

import mujoco
import numpy as np

from ros_difftransfer.engine.kitchen_scene import build_spec
from ros_difftransfer.engine.scene import load_model, per_task, visual_model
from ros_difftransfer.tasks import Task

#: Fields whose slopes are the effects themselves (exact), and the principal inertia (moments
#: and frame), whose slopes go to the bound's tensor written in the frame nearest the source's.
GEOMETRY_FIELDS = ("geom_pos", "geom_size", "body_pos")
INERTIA_FIELDS = ("body_inertia", "body_iquat")


def shape_problem(task: Task, m: mujoco.MjModel) -> str:
    """Why the task's shape effects do not fit its scene ('' when they do): each names a geom or
    a body of the scene."""
    for p in task.shape:
        for e in p.effects:
            try:
                (m.geom if e.kind == "geom" else m.body)(e.name)
            except KeyError:
                count = m.ngeom if e.kind == "geom" else m.nbody
                have = [(m.geom(i) if e.kind == "geom" else m.body(i)).name for i in range(count)]
                names = ", ".join(n for n in have if n)
                return f"shape.{p.name}: the scene has no {e.kind} {e.name!r} (its {e.kind}s: {names})"
    return ""


def sigma_of(task: Task, point: object) -> tuple[float, ...]:
    """A task point's shape σ, one value per shape parameter: its values after Δs (a point of
    Δs alone, a pose task's or a demonstration's, is at the source shape, σ = 0)."""
    arr = np.asarray(point, float).reshape(-1)
    if arr.size not in (6, 6 + len(task.shape)):
        raise ValueError(
            f"a point of task {task.name} is Δs (6 values) or Δs and its {len(task.shape)} shape "
            f"parameters ({6 + len(task.shape)} values), got {arr.size}"
        )
    return tuple(float(v) for v in (arr[6:] if arr.size > 6 else np.zeros(len(task.shape))))


def _sigma(task: Task, sigma: object) -> np.ndarray:
    arr = np.asarray(sigma, float).reshape(-1)
    if arr.shape != (len(task.shape),):
        raise ValueError(
            f"task {task.name} has {len(task.shape)} shape parameters "
            f"({', '.join(task.shape_names)}), got {arr.size} values"
        )
    return arr


def shape_spec(task: Task) -> mujoco.MjSpec:
    """The task's scene as a spec whose edited geoms are written as the compiled model holds them:
    a geom given by fromto gets its compiled pos, orientation and size instead (so that an
    effect on pos or size means what it says). An MJCF scene only: a kitchen task's scene at σ
    is `kitchen_scene.build_spec`'s (`shape_spec_at`)."""
    if task.kitchen is not None:
        raise ValueError(f"{task.name}: a franka_kitchen scene is made at σ by kitchen_scene.build_spec")
    spec = mujoco.MjSpec.from_file(str(task.scene_path))
    m0 = load_model(task)
    for name in {e.name for p in task.shape for e in p.effects if e.kind == "geom"}:
        g, gid = spec.geom(name), m0.geom(name).id
        if not np.all(np.isnan(g.fromto)):
            g.fromto = [np.nan] * 6
            g.pos, g.quat, g.size = m0.geom_pos[gid], m0.geom_quat[gid], m0.geom_size[gid]
    return spec


def shape_model(task: Task, sigma: object) -> mujoco.MjModel:
    """The task's scene at shape σ (one value per shape parameter), compiled by the C engine from
    the edited spec (its own copy, which the caller may change); σ = 0 is the source object."""
    return copy.copy(_compiled_at(task, tuple(float(v) for v in _sigma(task, sigma))))


def model_at(task: Task, point: object) -> mujoco.MjModel:
    """The C-engine model of a task point (Δs, then σ): the scene at σ, or the task's own model
    where σ is 0 or absent (not yet moved by Δs)."""
    sigma = sigma_of(task, point)
    if not task.shape or not any(sigma):
        return load_model(task)
    return shape_model(task, sigma)


def visual_model_at(task: Task, point: object) -> mujoco.MjModel:
    """The model that draws a task point (Δs, then σ): an MJCF scene's `model_at` (drawn as it
    is simulated), a kitchen task's drawn scene (every visual geom) at σ; not yet moved by Δs."""
    sigma = sigma_of(task, point)
    if task.kitchen is None:
        return model_at(task, point)
    if not task.shape or not any(sigma):
        return visual_model(task)
    return copy.copy(_visual_at(task, tuple(float(v) for v in _sigma(task, sigma))))


@per_task
@functools.lru_cache(maxsize=16)
def _visual_at(task: Task, sigma: tuple[float, ...]) -> mujoco.MjModel:
    return shape_spec_at(task, sigma, visual=True).compile()


def shape_spec_at(task: Task, sigma: object, visual: bool = False) -> mujoco.MjSpec:
    """The task's scene spec with its shape effects applied at σ, not yet compiled (a drawing
    adds its floor and lights to it). A kitchen task's is the scene made from the benchmark's
    model at σ (`kitchen_scene.build_spec`), with `visual` its drawn scene (an MJCF scene is
    drawn as it is simulated)."""
    if task.kitchen is not None:
        return build_spec(task, visual=visual, sigma=tuple(float(v) for v in _sigma(task, sigma)))
    spec = shape_spec(task)
    for p, value in zip(task.shape, _sigma(task, sigma), strict=True):
        for e in p.effects:
            e.apply(spec.geom(e.name) if e.kind == "geom" else spec.body(e.name), value)
    return spec


def grasp_at(task: Task, sigma: object) -> Task:
    """The task with its grasp (a kitchen task's `grasp:`, given on its body) at the object's
    shape σ: the grasp point moved with the geom on the grasp's body nearest it in the source
    scene, by that geom's pos effects (a handle moved along its door takes the grasp with it;
    other effects leave it). The source demonstration is made at σ = 0 and does not change; this
    is for what a grasp at the target shape needs (its reach, a demonstration there)."""
    values = _sigma(task, sigma)
    g = task.grasp
    if g is None or not np.any(values):
        return task
    m = load_model(task)
    body = m.body(g.body).id
    mine = [i for i in range(m.ngeom) if m.geom_bodyid[i] == body]
    if not mine:
        return task
    nearest = m.geom(min(mine, key=lambda i: float(np.linalg.norm(m.geom_pos[i] - np.asarray(g.position))))).name
    shift = np.zeros(3)
    for p, value in zip(task.shape, values, strict=True):
        for e in p.effects:
            if e.kind == "geom" and e.field == "pos" and e.name == nearest:
                shift += np.asarray(e.coefficients) * value
    position = tuple(float(v) for v in np.asarray(g.position, float) + shift)
    return dataclasses.replace(task, grasp=dataclasses.replace(g, position=position))


@per_task
@functools.lru_cache(maxsize=64)
def _compiled_at(task: Task, sigma: tuple[float, ...]) -> mujoco.MjModel:
    if not any(sigma):
        return load_model(task)
    return shape_spec_at(task, sigma).compile()


@dataclass(frozen=True)
class ShapeMap:
    """fields(σ) = `base`[f] + Σ_i σ_i · `slopes`[f][i], for each MjModel field f it names."""

    base: dict[str, np.ndarray]
    slopes: dict[str, np.ndarray]  # (k, *field's shape)

    def at(self, sigma: np.ndarray) -> dict[str, np.ndarray]:
        """The fields at σ (NumPy; the traced form is the simulator's)."""
        s = np.asarray(sigma, float)
        return {f: self.base[f] + np.tensordot(s, self.slopes[f], axes=1) for f in self.base}


def _mat(quat: np.ndarray) -> np.ndarray:
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, np.asarray(quat, float))
    return r.reshape(3, 3)


def _aligned(tensor: np.ndarray, quat0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A body-frame inertia tensor (3, 3) as principal moments and frame (w x y z), the frame
    the one nearest the source's principal frame `quat0` (its axes matched in order and sign,
    the quaternion on `quat0`'s side), so that moving from one to the other turns the least."""
    r0 = _mat(quat0)
    moments, vectors = np.linalg.eigh(tensor)
    fit = r0.T @ vectors  # fit[j, i]: source axis j against eigenvector i
    perm = max(itertools.permutations(range(3)), key=lambda p: sum(abs(fit[j, p[j]]) for j in range(3)))
    frame = vectors[:, perm] * np.where(np.diag(fit[:, perm]) < 0, -1.0, 1.0)
    if np.linalg.det(frame) < 0:
        frame[:, int(np.argmin(np.abs(np.diag(r0.T @ frame))))] *= -1.0
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, frame.reshape(-1))
    return np.asarray(moments)[list(perm)], quat if quat @ quat0 >= 0 else -quat


def _body_tensor(m: mujoco.MjModel, b: int) -> np.ndarray:
    """Body `b`'s inertia tensor about its centre of mass, in its inertial frame's parent axes."""
    r = _mat(m.body_iquat[b])
    return r @ np.diag(m.body_inertia[b]) @ r.T


def _numeric_fields(m: mujoco.MjModel) -> list[str]:
    return [
        n
        for n in dir(m)
        if n.startswith(("body_", "geom_", "dof_", "jnt_"))
        and isinstance(getattr(m, n, None), np.ndarray)
        and getattr(m, n).dtype.kind == "f"
    ]


@per_task
@functools.cache
def shape_map(task: Task) -> ShapeMap:
    """The affine map of the task's model over σ (see the module's docstring)."""
    m0 = load_model(task)
    k = len(task.shape)
    base = {f: np.array(getattr(m0, f)) for f in _numeric_fields(m0)}
    slopes = {f: np.zeros((k, *v.shape)) for f, v in base.items()}
    for i, p in enumerate(task.shape):
        for e in p.effects:
            field = f"{e.kind}_{e.field}"
            index = (m0.geom if e.kind == "geom" else m0.body)(e.name).id
            slopes[field][i, index] += np.asarray(e.coefficients)
        bound = p.high if abs(p.high) >= abs(p.low) else p.low
        sigma = np.zeros(k)
        sigma[i] = bound
        mb = shape_model(task, sigma)
        for f in base:
            if f in GEOMETRY_FIELDS or f in INERTIA_FIELDS:
                continue
            slopes[f][i] = (np.asarray(getattr(mb, f)) - base[f]) / bound
        for b in range(m0.nbody):
            moments, quat = _aligned(_body_tensor(mb, b), m0.body_iquat[b])
            slopes["body_inertia"][i, b] = (moments - base["body_inertia"][b]) / bound
            slopes["body_iquat"][i, b] = (quat - base["body_iquat"][b]) / bound
    moving = [f for f in base if np.any(slopes[f])]
    return ShapeMap({f: base[f] for f in moving}, {f: slopes[f] for f in moving})
