"""Differentiable rollouts of a task in MuJoCo MJX.

Small pure functions in MJX's own style (`f(model, data) -> data`), static shapes, and one
jit per task. Every action sequence runs through the robot's limit filter first (traced, so
gradients go through it), as the controller and the C replay run it. Δs enters as a traced
argument that moves the object's base body inside the jitted function, so a new Δs never
recompiles; a shape task's σ (the task point's last k numbers) is traced too, and sets the
model's geometry and inertia fields by the task's affine shape map
(:mod:`ros_difftransfer.engine.shape`). Everything is float64: float32 gives NaN gradients
through the solver's line search.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import hashlib
import io
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

import ros_difftransfer  # noqa: F401  (sets JAX_ENABLE_X64 and XLA_FLAGS before jax loads)

with contextlib.redirect_stdout(io.StringIO()):  # mjx prints "Failed to import warp" (optional GPU backend)
    from mujoco import mjx

from ros_difftransfer.engine.scene import SceneInfo, initial_qpos, load_model, scene_info
from ros_difftransfer.engine.shape import ShapeMap, shape_map
from ros_difftransfer.sim import limits as sim_limits
from ros_difftransfer.sim.exported import Exported
from ros_difftransfer.tasks import Task
from ros_difftransfer.tasks import limits as task_limits

jax.config.update("jax_enable_x64", True)


def cache_dir() -> Path | None:
    """The persistent compilation cache's folder ($DIFFTRANSFER_JAX_CACHE; "0": none)."""
    cache = os.environ.get("DIFFTRANSFER_JAX_CACHE", str(Path.home() / ".cache" / "ros_difftransfer" / "jax"))
    return Path(cache) if cache and cache != "0" else None


def _enable_compilation_cache() -> None:
    """Persist XLA executables across processes: a cold gradient compile takes a minute."""
    cache = cache_dir()
    if cache is not None:
        jax.config.update("jax_compilation_cache_dir", str(cache))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


_enable_compilation_cache()


@dataclass(frozen=True)
class Trajectory:
    """One rollout, per control step: robot joints (T, m), object joint (T,), object base pose
    (T, 6) as Δs relative to the source pose, and L_task."""

    robot_qpos: np.ndarray
    object_joint: np.ndarray
    base_pose: np.ndarray
    loss: float


def rpy_to_quat(rpy: jnp.ndarray) -> jnp.ndarray:
    """Quaternion (w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, cp, cy = jnp.cos(rpy / 2.0)
    sr, sp, sy = jnp.sin(rpy / 2.0)
    return jnp.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def quat_mul(a: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return jnp.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def base_pose(pos0: np.ndarray, quat0: np.ndarray, delta: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """The object's base pose after the change Δs from its source pose, traced (no recompile per Δs).

    The NumPy one that the C-engine replay uses is :func:`ros_difftransfer.tasks.pose.base_pose`."""
    return pos0 + delta[:3], quat_mul(rpy_to_quat(delta[3:6]), quat0)


def place_object(info: SceneInfo, m: mjx.Model, delta: jnp.ndarray) -> mjx.Model:
    """The model with the object's base body moved by Δs (traced: no recompile per Δs)."""
    pos, quat = base_pose(info.base_pos0, info.base_quat0, delta)
    return m.replace(
        body_pos=m.body_pos.at[info.base_body].set(pos), body_quat=m.body_quat.at[info.base_body].set(quat)
    )


@dataclass(frozen=True)
class TracedShape:
    """A task's affine shape map as constants of the traced functions: per field, its value at
    σ = 0 and its slope per shape parameter (k, ...)."""

    base: dict[str, jnp.ndarray]
    slopes: dict[str, jnp.ndarray]

    @staticmethod
    def of(shape: ShapeMap, m: mjx.Model) -> TracedShape:
        """The map's fields that the MJX model has (the others do not enter a rollout)."""
        names = [f for f in shape.base if hasattr(m, f)]
        return TracedShape(
            {f: jnp.asarray(shape.base[f]) for f in names}, {f: jnp.asarray(shape.slopes[f]) for f in names}
        )


def shape_object(shape: TracedShape, m: mjx.Model, sigma: jnp.ndarray) -> mjx.Model:
    """The model at shape σ: each mapped field = its source value + Σ_i σ_i · slope_i, the
    principal inertia frames' quaternions normalised (traced: no recompile per σ). Call it before
    `place_object`, whose base pose it must not undo (the base body is no shape effect's)."""
    fields = {f: shape.base[f] + jnp.tensordot(sigma, shape.slopes[f], axes=1) for f in shape.base}
    if "body_iquat" in fields:
        q = fields["body_iquat"]
        fields["body_iquat"] = q / jnp.linalg.norm(q, axis=-1, keepdims=True)
    return m.replace(**fields)


def physics_step(m: mjx.Model, d: mjx.Data, passes: int = 1) -> mjx.Data:
    """One physics step whose constraint solve is `passes` one-iteration Newton passes, each
    warm-started from the last: the C engine's `passes` iterations, differentiable (MJX's own
    loop over more than one iteration is a while_loop, which reverse mode cannot go through)."""
    if passes == 1:
        return mjx.step(m, d)
    d = mjx.forward(m, d)
    for _ in range(passes - 1):
        d = mjx.solve(m, d.replace(qacc_warmstart=d.qacc))
    return mjx.euler(m, d)


def control_step(m: mjx.Model, d: mjx.Data, a: jnp.ndarray, substeps: int = 1, passes: int = 1) -> mjx.Data:
    """One control step: hold the position targets `a` for `substeps` physics steps."""
    d = d.replace(ctrl=a)
    if substeps == 1:
        return physics_step(m, d, passes)
    d, _ = jax.lax.scan(lambda d, _: (physics_step(m, d, passes), None), d, None, length=substeps)
    return d


#: `control_step` as a `jax.checkpoint`: reverse mode keeps one Data per control step and runs the
#: step's physics steps again on the way back, instead of keeping every physics step's and solver
#: pass's intermediates. Measured on the 2-core VM (the source demonstration's value_and_grad,
#: cold): the kitchen light switch's peak memory 5.96 -> 2.53 GB and 9.1 -> 7.2 s a gradient, the
#: gradient the same to 1e-9.
remat_control_step = jax.checkpoint(control_step, static_argnums=(3, 4))


def check_actions(task: Task, actions: np.ndarray, steps: int, dof: int) -> np.ndarray:
    """`actions` as a finite float64 (T, m) array, or ValueError saying what is wrong."""
    arr = np.asarray(actions, dtype=float)
    if arr.shape != (steps, dof):
        raise ValueError(f"actions for {task.name} must be T x m = {steps} x {dof}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("actions must be finite (found NaN or Inf)")
    return arr


#: MJX's line-search iterations. The scenes ask for 16, which the C engine needs: with 4, its
#: line search does not converge where the fingertip presses a part into its joint limit, and
#: the part jumps (measured: 3 of 65 Close Grill transfers ended 13-92° from MJX's result; with 16
#: the C replay of the source actions at the 21 held-out targets is within 0.005° of MJX, was
#: 0.63°). MJX's own line search gives identical rollouts and gradients at 4 and 16 in these
#: scenes (measured), and 16 costs it 2.8x the time, so MJX runs 4.
MJX_LS_ITERATIONS = 4


class Simulator:
    """The compiled MJX functions of one task: rollout, value_and_grad, and their vmapped forms.

    Build with `get_simulator(task)`, which caches one per task and process (one jit per task).
    """

    def __init__(self, task: Task) -> None:
        self.task = task
        self.mj_model = load_model(task)
        self.info = scene_info(task, self.mj_model)
        traced = copy.copy(self.mj_model)
        traced.opt.ls_iterations = min(int(traced.opt.ls_iterations), MJX_LS_ITERATIONS)
        passes, traced.opt.iterations = int(traced.opt.iterations), 1
        if int(traced.opt.integrator) != int(mujoco.mjtIntegrator.mjINT_EULER) and passes > 1:
            raise ValueError(f"{task.name}: several solver iterations need the Euler integrator")
        self.mjx_model = mjx.put_model(traced)
        self.m = len(task.robot.joints)
        self.T = task.steps
        self.control_dt = float(self.mj_model.opt.timestep) * task.substeps
        substeps = task.substeps
        self.qpos0 = initial_qpos(task, self.mj_model, self.info)
        self.ctrl_low = np.array(self.mj_model.actuator_ctrlrange[:, 0])
        self.ctrl_high = np.array(self.mj_model.actuator_ctrlrange[:, 1])
        d0 = mjx.make_data(self.mjx_model)
        self._d0 = d0.replace(qpos=jnp.asarray(self.qpos0), ctrl=jnp.asarray(self.qpos0[self.info.arm_qpos]))
        self._q0 = jnp.asarray(self.qpos0)
        goal = task.from_unit(task.goal)
        scale = task.to_unit(1.0)
        info, mx, base = self.info, self.mjx_model, self._d0
        limit = sim_limits.limit_filter(task.robot.limits, self.control_dt, self.T)
        self.dim = task.dim
        shape = TracedShape.of(shape_map(task), mx) if task.shape else None

        def simulate(actions: jnp.ndarray, delta: jnp.ndarray, q0: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
            mp = place_object(info, mx if shape is None else shape_object(shape, mx, delta[6:]), delta)
            d0 = base.replace(qpos=q0, ctrl=q0[info.arm_qpos])
            actions = limit(actions, q0[info.arm_qpos])

            def body(d: mjx.Data, a: jnp.ndarray) -> tuple[mjx.Data, tuple[jnp.ndarray, jnp.ndarray]]:
                d = remat_control_step(mp, d, a, substeps, passes)
                return d, (d.qpos[info.arm_qpos], d.qpos[info.object_qpos])

            _, (qr, qo) = jax.lax.scan(body, mjx.forward(mp, d0), actions)
            return qr, qo

        def loss_fn(
            actions: jnp.ndarray, delta: jnp.ndarray, q0: jnp.ndarray
        ) -> tuple[jnp.ndarray, tuple[jnp.ndarray, jnp.ndarray]]:
            qr, qo = simulate(actions, delta, q0)
            return ((qo[-1] - goal) * scale) ** 2, (qr, qo)

        vg = jax.value_and_grad(loss_fn, has_aux=True)
        shape_key = None
        if shape is not None:
            slopes = b"".join(np.asarray(v).tobytes() for v in shape.slopes.values())
            shape_key = hashlib.sha256(repr(task.shape).encode() + slopes).hexdigest()
        key = trace_key(task, traced, (goal, scale, substeps, passes, shape_key), self.qpos0)
        where = cache_dir()
        where = where / "exported" if where is not None else None
        self._rollout = Exported(loss_fn, f"{task.name}-rollout", key, where)
        self._value_and_grad = Exported(vg, f"{task.name}-value_and_grad", key, where)
        self._rollout_batch = Exported(
            jax.vmap(loss_fn, in_axes=(0, 0, None)), f"{task.name}-rollout_batch", key, where
        )
        self._value_and_grad_batch = Exported(
            jax.vmap(vg, in_axes=(0, 0, None)), f"{task.name}-value_and_grad_batch", key, where
        )

    def _q0_for(self, robot_q0: np.ndarray | None) -> jnp.ndarray:
        if robot_q0 is None:
            return self._q0
        return self._q0.at[self.info.arm_qpos].set(jnp.asarray(robot_q0, float))

    def check_actions(self, actions: np.ndarray) -> np.ndarray:
        return check_actions(self.task, actions, self.T, self.m)

    def point(self, delta: np.ndarray) -> jnp.ndarray:
        """Task points (..., 6 + k) of Δs or (Δs, σ): Δs alone (6) is at the source shape, σ = 0."""
        d = np.asarray(delta, float)
        if d.shape[-1] == 6 and self.dim > 6:
            d = np.concatenate([d, np.zeros((*d.shape[:-1], self.dim - 6))], axis=-1)
        return jnp.asarray(d)

    def rollout(self, actions: np.ndarray, delta: np.ndarray, robot_q0: np.ndarray | None = None) -> Trajectory:
        """Simulate A at Δs: the trajectory per control step and L_task."""
        a = self.check_actions(actions)
        loss, (qr, qo) = self._rollout(jnp.asarray(a), self.point(delta), self._q0_for(robot_q0))
        pose = np.tile(np.asarray(delta, float)[:6], (self.T, 1))
        return Trajectory(np.asarray(qr), np.asarray(qo), pose, float(loss))

    def value_and_grad(
        self, actions: np.ndarray, delta: np.ndarray, robot_q0: np.ndarray | None = None
    ) -> tuple[float, np.ndarray, Trajectory]:
        """L_task, dL_task/dA and the trajectory, in one pass."""
        a = self.check_actions(actions)
        (loss, (qr, qo)), g = self._value_and_grad(jnp.asarray(a), self.point(delta), self._q0_for(robot_q0))
        pose = np.tile(np.asarray(delta, float)[:6], (self.T, 1))
        traj = Trajectory(np.asarray(qr), np.asarray(qo), pose, float(loss))
        return float(loss), np.asarray(g), traj

    def rollout_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """L_task (B,) and object joint (B, T) for B action sequences at B deltas."""
        loss, (_, qo) = self._rollout_batch(jnp.asarray(actions, float), self.point(deltas), self._q0)
        return np.asarray(loss), np.asarray(qo)

    def value_and_grad_batch(self, actions: np.ndarray, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """L_task (B,) and gradients (B, T, m) for B action sequences at B deltas."""
        (loss, _), g = self._value_and_grad_batch(jnp.asarray(actions, float), self.point(deltas), self._q0)
        return np.asarray(loss), np.asarray(g)

    def warm(self, rollout_batches: Sequence[int] = (), gradient_batches: Sequence[int] = ()) -> None:
        """Compile (or load from the caches) the rollout, the gradient and the batched forms of these
        sizes, so that the first request pays for none of them."""
        a, d = jnp.zeros((self.T, self.m)), jnp.zeros(self.dim)
        jobs = [(self._rollout, (a, d, self._q0)), (self._value_and_grad, (a, d, self._q0))]
        for fn, sizes in ((self._rollout_batch, rollout_batches), (self._value_and_grad_batch, gradient_batches)):
            jobs += [(fn, (jnp.zeros((b, self.T, self.m)), jnp.zeros((b, self.dim)), self._q0)) for b in sizes]
        for fn, args in jobs:
            jax.block_until_ready(fn(*args))

    def jit_cache_sizes(self) -> dict[str, int]:
        """How many executables each jitted function holds: a new Δs must not add one."""
        return {"rollout": self._rollout.cache_size(), "value_and_grad": self._value_and_grad.cache_size()}


def trace_key(task: Task, traced: mujoco.MjModel, constants: tuple, qpos0: np.ndarray) -> str:
    """A digest of everything a Simulator's traced functions depend on: this module's code, the
    versions of JAX, MuJoCo and the package, the traced model (options included) and the task's
    constants, so an exported trace is reused only where it would trace the same."""
    model = np.empty(mujoco.mj_sizeModel(traced), dtype=np.uint8)
    mujoco.mj_saveModel(traced, None, model)
    h = hashlib.sha256()
    for part in (
        Path(__file__).read_bytes(),
        Path(ros_difftransfer.__file__).read_bytes(),
        Path(sim_limits.__file__).read_bytes(),
        Path(task_limits.__file__).read_bytes(),
        model.tobytes(),
        np.asarray(qpos0, float).tobytes(),
    ):
        h.update(hashlib.sha256(part).digest())
    h.update(
        repr(
            (
                jax.__version__,
                ros_difftransfer._installed_jaxlib(),
                mujoco.__version__,
                ros_difftransfer.__version__,
                task.name,
                task.steps,
                constants,
                task.robot.limits,
                MJX_LS_ITERATIONS,
            )
        ).encode()
    )
    return h.hexdigest()


@functools.cache
def get_simulator(task: Task) -> Simulator:
    """The process-wide Simulator of `task` (compiled lazily, once)."""
    return Simulator(task)
