"""A perturbation sweep: an action sequence replayed in C MuJoCo over seeded, perturbed models.

What a user about to run a trajectory on hardware asks: does it still succeed when the world is
not quite the model? Each sample scales the contacts' sliding friction, every body's mass and
inertia, the position servos' stiffness and the physics step, and offsets the pose Δs moves (the
object's, or a kitchen robot's docking) from the Δs the actions were solved for. The actions,
filtered once as the robot's controller runs them, are replayed in the perturbed scene
(`replay.replay_executed`) and, for a task with a benchmark, also judged by the benchmark in its
perturbed unmodified model (`judge.judge_in`), the same perturbation applied to both. Sample 0 is
unperturbed, so the nominal result is always among the samples. No JAX, no ROS.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from ros_difftransfer.engine.controller import executed
from ros_difftransfer.engine.judge import benchmark_model, judge_in
from ros_difftransfer.engine.replay import replay_executed
from ros_difftransfer.engine.scene import control_dt
from ros_difftransfer.engine.shape import model_at
from ros_difftransfer.tasks import Task

#: Samples of a sweep unless told: a success rate near 90 % to about ±10 % (two standard errors), in
#: seconds for a paper task and half a minute for a kitchen one.
SAMPLES = 32
#: Sliding friction factor: real contact friction is rarely known to better than ±30 %.
FRICTION = (0.7, 1.3)
#: Mass and inertia factor per body: CAD and URDF masses of links and furniture are off by up to ±20 %.
MASS = (0.8, 1.2)
#: Position servos' stiffness factor: a tuned joint controller's kp is known to about ±10 %.
GAIN = (0.9, 1.1)
#: Half-widths of the object pose's offset (x, y, z in m; roll, pitch, yaw in rad): a calibrated
#: camera's error, ±3 mm and ±1°.
POSE = (0.003, 0.003, 0.003, math.radians(1.0), math.radians(1.0), math.radians(1.0))
#: Physics step factor: a result that holds at one step only is an artefact of the integrator.
TIMESTEP = (0.8, 1.2)
#: The share of samples that must succeed (and the nominal with them) for a sweep to pass: a
#: trajectory that fails one world in ten is not one to run unattended.
MIN_RATE = 0.9


def _factor_range(name: str, r: tuple[float, float]) -> None:
    if not (len(r) == 2 and 0 < r[0] <= r[1] and math.isfinite(r[1])):
        raise ValueError(f"perturbation range {name} must be (low, high) with 0 < low <= high, got {r}")


@dataclass(frozen=True)
class Ranges:
    """How far each perturbation reaches: factors uniform in (low, high); the pose's offset
    uniform in ± its six half-widths (m, rad)."""

    friction: tuple[float, float] = FRICTION
    mass: tuple[float, float] = MASS
    gain: tuple[float, float] = GAIN
    pose: tuple[float, ...] = POSE
    timestep: tuple[float, float] = TIMESTEP

    def __post_init__(self) -> None:
        for name in ("friction", "mass", "gain", "timestep"):
            _factor_range(name, getattr(self, name))
        if len(self.pose) != 6 or not all(math.isfinite(h) and h >= 0 for h in self.pose):
            raise ValueError(f"perturbation range pose must be six half-widths >= 0 (m, rad), got {self.pose}")

    def to_json(self) -> dict[str, Any]:
        return {
            "friction": list(self.friction),
            "mass": list(self.mass),
            "gain": list(self.gain),
            "pose": list(self.pose),
            "timestep": list(self.timestep),
        }

    def describe(self) -> str:
        xyz, rpy = max(self.pose[:3]), max(self.pose[3:])
        return (
            f"friction x{list(self.friction)}, mass x{list(self.mass)} per body, kp x{list(self.gain)}, "
            f"pose ±{xyz * 1e3:.3g} mm ±{math.degrees(rpy):.3g}°, step x{list(self.timestep)}"
        )


@dataclass(frozen=True)
class Perturbation:
    """One sample's perturbation: factors of the sliding friction, of each body's mass and inertia
    (by `body_key`; a body not named keeps its own), of the position servos' kp and of the physics
    step, and the offset (m, rad) added to Δs. The default is no perturbation."""

    friction: float = 1.0
    masses: tuple[tuple[str, float], ...] = ()
    gain: float = 1.0
    pose: tuple[float, ...] = (0.0,) * 6
    timestep: float = 1.0

    def to_json(self) -> dict[str, Any]:
        return {
            "friction": self.friction,
            "masses": dict(self.masses),
            "gain": self.gain,
            "pose": list(self.pose),
            "timestep": self.timestep,
        }


def body_key(m: mujoco.MjModel, body: int) -> str:
    """The name a body's mass factor goes by: its name (the same body in a scene and in the
    benchmark's model), else its index."""
    return m.body(body).name or f"body {body}"


def draw(n: int, seed: int, bodies: Sequence[str], ranges: Ranges = Ranges()) -> tuple[Perturbation, ...]:
    """`n` perturbations of seed `seed`, one mass factor per name in `bodies`: sample 0 none,
    sample i its own draws from a numpy Generator seeded by (seed, i), so that a sweep's samples
    are the first of any longer one's."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"a perturbation sweep needs N >= 1 samples, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"a perturbation seed must be a whole number >= 0, got {seed!r}")
    out = [Perturbation()]
    half = np.asarray(ranges.pose, float)
    for i in range(1, int(n)):
        rng = np.random.default_rng([int(seed), i])
        out.append(
            Perturbation(
                friction=float(rng.uniform(*ranges.friction)),
                masses=tuple(zip(bodies, (float(f) for f in rng.uniform(*ranges.mass, size=len(bodies))), strict=True)),
                gain=float(rng.uniform(*ranges.gain)),
                pose=tuple(float(x) for x in rng.uniform(-half, half)),
                timestep=float(rng.uniform(*ranges.timestep)),
            )
        )
    return tuple(out)


def position_servos(m: mujoco.MjModel) -> np.ndarray:
    """The actuators of `m` that are position servos (fixed gain kp, affine bias -kp q - kv q̇), by index."""
    return np.flatnonzero(
        (m.actuator_gaintype == mujoco.mjtGain.mjGAIN_FIXED)
        & (m.actuator_biastype == mujoco.mjtBias.mjBIAS_AFFINE)
        & (m.actuator_biasprm[:, 0] == 0)
        & np.isclose(m.actuator_gainprm[:, 0], -m.actuator_biasprm[:, 1])
    )


def substeps_for(period: float, timestep: float) -> int:
    """The physics steps per control step at `timestep`: the whole number (>= 1) whose product
    with it is nearest the control period `period`."""
    return max(1, round(period / timestep))


def apply(m: mujoco.MjModel, p: Perturbation, period: float) -> tuple[mujoco.MjModel, int]:
    """A copy of `m` perturbed by `p` (all but its pose, which is an offset to the Δs that moves the
    base), and its substeps per control step of `period` s (`substeps_for`). Friction: every geom's
    sliding friction and every explicit contact pair's (a pair's own overrides its geoms'). Masses:
    `body_mass` and `body_inertia` together, the constants derived from them recomputed
    (`mj_setConst`) as a compiler would. Gains: kp of every position servo (gain and bias together,
    so it stays one). Step: `opt.timestep`."""
    m = copy.copy(m)
    m.geom_friction[:, 0] *= p.friction
    m.pair_friction[:, :2] *= p.friction
    masses = dict(p.masses)
    if any(f != 1.0 for f in masses.values()):
        f = np.array([masses.get(body_key(m, b), 1.0) for b in range(m.nbody)])
        m.body_mass[:] *= f
        m.body_inertia[:] *= f[:, None]
        mujoco.mj_setConst(m, mujoco.MjData(m))
    servo = position_servos(m)
    m.actuator_gainprm[servo, 0] *= p.gain
    m.actuator_biasprm[servo, 1] *= p.gain
    m.opt.timestep *= p.timestep
    return m, substeps_for(period, float(m.opt.timestep))


@dataclass(frozen=True)
class Sample:
    """One perturbed replay: its perturbation, the scene's substeps and the control period they
    make (s), the scene replay's d (task unit) and success, and for a task with a benchmark the
    benchmark judge's d (its element's state, rad or m), success and control period."""

    perturbation: Perturbation
    substeps: int
    control_dt: float
    distance: float
    success: bool
    benchmark_distance: float | None = None
    benchmark_success: bool | None = None
    benchmark_control_dt: float | None = None

    @property
    def passed(self) -> bool:
        """The verdict that counts: the benchmark judge's where there is one, else the replay's."""
        return self.success if self.benchmark_success is None else self.benchmark_success

    def to_json(self, index: int) -> dict[str, Any]:
        return {
            "sample": index,
            **self.perturbation.to_json(),
            "substeps": self.substeps,
            "control_dt": self.control_dt,
            "distance": self.distance,
            "success": self.success,
            "benchmark_distance": self.benchmark_distance,
            "benchmark_success": self.benchmark_success,
            "benchmark_control_dt": self.benchmark_control_dt,
        }


def spread(values: Sequence[float]) -> dict[str, float]:
    """min, 10th percentile, median, 90th percentile and max of `values`."""
    v = np.asarray(values, float)
    p10, median, p90 = np.percentile(v, [10, 50, 90])
    return {"min": float(v.min()), "p10": float(p10), "median": float(median), "p90": float(p90), "max": float(v.max())}


def _line(s: dict[str, float]) -> str:
    return "  ".join(f"{k} {v:.4g}" for k, v in s.items())


@dataclass(frozen=True)
class Sweep:
    """A perturbation sweep's samples (sample 0: the nominal replay) and what they add up to."""

    task: str
    unit: str
    benchmark: str | None
    seed: int
    control_dt: float
    ranges: Ranges
    samples: tuple[Sample, ...] = field(repr=False)

    @property
    def nominal(self) -> Sample:
        return self.samples[0]

    @property
    def success_rate(self) -> float:
        """The share of scene replays that succeed."""
        return float(np.mean([s.success for s in self.samples]))

    @property
    def benchmark_success_rate(self) -> float | None:
        """The share of benchmark verdicts that succeed (None: the task has no benchmark)."""
        if self.benchmark is None:
            return None
        return float(np.mean([bool(s.benchmark_success) for s in self.samples]))

    def _benchmark_distances(self) -> list[float]:
        return [s.benchmark_distance for s in self.samples if s.benchmark_distance is not None]

    def _benchmark_periods(self) -> list[float]:
        return [s.benchmark_control_dt for s in self.samples if s.benchmark_control_dt is not None]

    @property
    def rate(self) -> float:
        """The share of samples that pass (`Sample.passed`)."""
        return float(np.mean([s.passed for s in self.samples]))

    def passes(self, min_rate: float = MIN_RATE) -> bool:
        """Whether the nominal sample passes and at least `min_rate` of all do."""
        return self.nominal.passed and self.rate >= min_rate

    def summary(self, min_rate: float = MIN_RATE) -> dict[str, Any]:
        """The sweep in numbers (JSON), without its rows."""
        out: dict[str, Any] = {
            "task": self.task,
            "samples": len(self.samples),
            "seed": self.seed,
            "ranges": self.ranges.to_json(),
            "control_dt": self.control_dt,
            "control_dt_range": [min(s.control_dt for s in self.samples), max(s.control_dt for s in self.samples)],
            "distance_unit": self.unit,
            "nominal_distance": self.nominal.distance,
            "nominal_success": self.nominal.success,
            "success_rate": self.success_rate,
            "distance": spread([s.distance for s in self.samples]),
        }
        if self.benchmark is not None:
            out |= {
                "benchmark": self.benchmark,
                "benchmark_nominal_distance": self.nominal.benchmark_distance,
                "benchmark_nominal_success": self.nominal.benchmark_success,
                "benchmark_success_rate": self.benchmark_success_rate,
                "benchmark_distance": spread(self._benchmark_distances()),
                "benchmark_control_dt_range": [min(self._benchmark_periods()), max(self._benchmark_periods())],
            }
        return out | {"rate": self.rate, "min_rate": min_rate, "passed": self.passes(min_rate)}

    def rows(self) -> list[dict[str, Any]]:
        return [s.to_json(i) for i, s in enumerate(self.samples)]

    def describe(self, min_rate: float = MIN_RATE) -> str:
        """The sweep as a user reads it: the nominal verdict, the success rate, d's spread (and
        the benchmark judge's), the control periods the step's scaling came to, and whether it passes."""
        n, nominal = len(self.samples), self.nominal
        periods = [s.control_dt * 1e3 for s in self.samples]
        theirs = [t * 1e3 for t in self._benchmark_periods()]
        lines = [
            f"{self.task}: {n} replays in perturbed models, seed {self.seed}, sample 0 unperturbed",
            f"  perturbed: {self.ranges.describe()}",
            f"  control period {min(periods):.4g}-{max(periods):.4g} ms"
            + (f" (the benchmark's model: {min(theirs):.4g}-{max(theirs):.4g} ms)" if theirs else "")
            + f", the task's {self.control_dt * 1e3:.4g} ms",
            f"  scene replay: nominal d = {nominal.distance:.4g} {self.unit}, success {nominal.success}; "
            f"success rate {sum(s.success for s in self.samples)}/{n} = {self.success_rate:.0%}",
            f"    d [{self.unit}]: {_line(spread([s.distance for s in self.samples]))}",
        ]
        if self.benchmark is not None:
            ok = sum(bool(s.benchmark_success) for s in self.samples)
            lines += [
                f"  benchmark judge ({self.benchmark}): nominal d = {nominal.benchmark_distance:.4g}, "
                f"success {nominal.benchmark_success}; success rate {ok}/{n} = {self.benchmark_success_rate:.0%}",
                f"    d [its element's state to the goal]: {_line(spread(self._benchmark_distances()))}",
            ]
        judge = "the benchmark judge's" if self.benchmark is not None else "the replay's"
        verdict = "passes" if self.passes(min_rate) else "fails"
        lines.append(
            f"  {verdict}: {judge} rate {self.rate:.0%} against the minimum {min_rate:.0%}, nominal {nominal.passed}"
        )
        return "\n".join(lines)


def sweep(
    task: Task,
    actions: np.ndarray,
    delta: np.ndarray,
    n: int = SAMPLES,
    seed: int = 0,
    *,
    robot_q0: np.ndarray | None = None,
    robot_qd0: np.ndarray | None = None,
    solver_iterations: int | None = None,
    ranges: Ranges = Ranges(),
) -> Sweep:
    """Replay `actions` (T, m), solved for Δs `delta`, in `n` perturbed copies of the task's scene
    (`draw`, `apply`; the pose's offset added to Δs), and for a task with a benchmark judge each in
    the benchmark's unmodified model under the same perturbation; `solver_iterations` overrides
    the scene's. A shape task's `delta` is its task point (Δs, then σ): the sweep perturbs the
    target shape's exact model."""
    delta = np.asarray(delta, float)
    if delta.shape != (task.dim,) and delta.shape != (6,):
        raise ValueError(
            f"Δs must be 6 numbers (dx, dy, dz, droll, dpitch, dyaw){', then the shape' if task.shape else ''},"
            f" got shape {delta.shape}"
        )
    scene, period = model_at(task, delta), control_dt(task)
    keys = [body_key(scene, b) for b in range(scene.nbody)]
    if task.benchmark is not None:
        bench = benchmark_model(task, delta)
        keys += [k for k in (body_key(bench, b) for b in range(bench.nbody)) if k not in keys]
    commanded = executed(task, actions, robot_q0)
    samples = []
    for p in draw(n, seed, keys, ranges):
        moved = delta + np.pad(np.asarray(p.pose, float), (0, delta.size - 6))
        m, k = apply(scene, p, period)
        rep = replay_executed(task, commanded, moved, robot_q0, robot_qd0, solver_iterations, model=m, substeps=k)
        extra: dict[str, Any] = {}
        if task.benchmark is not None:
            b, kb = apply(benchmark_model(task, moved), p, period)
            v = judge_in(task, b, commanded, kb * float(b.opt.timestep), robot_q0)
            extra = {
                "benchmark_distance": v.distance,
                "benchmark_success": v.success,
                "benchmark_control_dt": kb * float(b.opt.timestep),
            }
        samples.append(Sample(p, k, k * float(m.opt.timestep), rep.distance, rep.success, **extra))
    return Sweep(task.name, task.unit, task.benchmark, int(seed), period, ranges, tuple(samples))
