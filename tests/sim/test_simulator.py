"""The differentiable rollout: scenes, source demos in both engines, gradients, no recompiles."""

import mujoco
import numpy as np
import pytest

from ros_difftransfer.engine.demos import load_source
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.engine.scene import load_model
from ros_difftransfer.sim.simulator import get_simulator
from ros_difftransfer.tasks import DEG, PAPER_TASKS, get_task

# MJX (one solver iteration, traced) against C MuJoCo (same MJCF) on the source demos.
ENGINE_TOLERANCE = {"deg": 0.5, "m": 0.005}


@pytest.mark.parametrize("name", PAPER_TASKS)
def test_scene_loads_in_both_engines(name: str) -> None:
    sim = get_simulator(get_task(name))
    m = load_model(get_task(name))
    assert m.nu == sim.m == 7
    assert sim.mjx_model.nq == m.nq
    assert m.opt.iterations == 1 and m.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert not any(m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH for g in range(m.ngeom))


@pytest.mark.parametrize("name", PAPER_TASKS)
def test_source_demo_succeeds_in_both_engines(name: str) -> None:
    task = get_task(name)
    sim = get_simulator(get_task(name))
    actions = load_source(task).actuator_targets
    traj = sim.rollout(actions, np.zeros(6))
    d_mjx = task.distance(traj.object_joint[-1])
    rep = replay(task, actions, np.zeros(6))
    assert task.succeeded(traj.object_joint[-1]), f"MJX: d = {d_mjx}"
    assert rep.success, f"C MuJoCo: d = {rep.distance}"
    assert abs(d_mjx - rep.distance) <= ENGINE_TOLERANCE[task.unit]
    # transients (a lid bouncing on its stop) may differ more than the end state
    np.testing.assert_allclose(traj.object_joint, rep.object_joint, atol=task.from_unit(task.success_threshold))
    # the object really moved from its initial value to the goal
    assert abs(task.to_unit(traj.object_joint[-1]) - task.initial) > 5 * task.success_threshold


def test_new_delta_moves_object_without_recompiling() -> None:
    sim = get_simulator(get_task("open_door"))
    actions = load_source(sim.task).actuator_targets
    first = sim.rollout(actions, np.zeros(6))
    sizes = sim.jit_cache_sizes()
    moved = sim.rollout(actions, np.array([0.10, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert sim.jit_cache_sizes()["rollout"] == sizes["rollout"]
    # 10 cm further away, the scripted push reaches the door later and opens it less
    assert abs(moved.object_joint[-1] - first.object_joint[-1]) > 5 * DEG
    np.testing.assert_allclose(moved.base_pose[:, 0], 0.10)


@pytest.mark.parametrize("name", PAPER_TASKS)
def test_gradient_is_finite_and_matches_finite_differences(name: str) -> None:
    sim = get_simulator(get_task(name))
    actions = load_source(sim.task).actuator_targets
    delta = np.zeros(6)
    loss, grad, _ = sim.value_and_grad(actions, delta)
    assert np.all(np.isfinite(grad)) and np.any(grad != 0)
    rng = np.random.default_rng(0)
    # contact events lie within ~1e-4 rad of the demo along random directions: probe closer
    eps = 1e-6
    dirs = rng.standard_normal((3, *actions.shape))
    batch = np.concatenate([actions + eps * dirs, actions - eps * dirs])
    losses, _ = sim.rollout_batch(batch, np.zeros((6, 6)))
    fd = (losses[:3] - losses[3:]) / (2 * eps)
    ad = np.einsum("ktm,tm->k", dirs, grad)
    np.testing.assert_allclose(ad, fd, rtol=1e-2, atol=1e-3 * np.abs(fd).max())


def test_batched_value_and_grad_equals_single() -> None:
    sim = get_simulator(get_task("open_door"))
    actions = load_source(sim.task).actuator_targets
    deltas = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.02, -0.02, 0.0, 0.0, 0.0, 5 * DEG]])
    losses, grads = sim.value_and_grad_batch(np.stack([actions, actions]), deltas)
    for k in range(2):
        loss, grad, _ = sim.value_and_grad(actions, deltas[k])
        assert losses[k] == pytest.approx(loss, rel=1e-9, abs=1e-12)
        np.testing.assert_allclose(grads[k], grad, rtol=1e-7, atol=1e-9)
    assert losses[0] != losses[1]


def test_rollout_refuses_misshaped_actions() -> None:
    sim = get_simulator(get_task("open_door"))
    with pytest.raises(ValueError, match="T x m"):
        sim.rollout(np.zeros((3, 7)), np.zeros(6))
    bad = load_source(sim.task).actuator_targets.copy()
    bad[4, 2] = np.nan
    with pytest.raises(ValueError, match="finite"):
        sim.rollout(bad, np.zeros(6))


#: A hinged paddle under a position servo, driven into its joint's stop: a constraint, several
#: solver passes, a model that compiles fast (no collision functions to trace).
_PADDLE = """
<mujoco><option timestep="0.005" iterations="1"/>
  <worldbody><body><joint name="hinge" axis="0 0 1" limited="true" range="-0.2 0.5"/>
    <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" contype="0" conaffinity="0"/></body>
  </worldbody>
  <actuator><position joint="hinge" kp="50"/></actuator>
</mujoco>
"""


def test_checkpointed_control_step_has_the_plain_gradient() -> None:
    """The rollout's control steps are checkpointed (memory); the gradient must be unchanged."""
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    from ros_difftransfer.sim.simulator import control_step, remat_control_step

    m = mjx.put_model(mujoco.MjModel.from_xml_string(_PADDLE))
    d0 = mjx.forward(m, mjx.make_data(m).replace(qpos=jnp.array([0.6])))
    actions = jnp.linspace(0.4, -0.3, 6)[:, None]

    def loss(step, a: jnp.ndarray) -> jnp.ndarray:
        d, qs = jax.lax.scan(lambda d, u: (step(m, d, u, 2, 2),) * 2, d0, a)
        return jnp.sum(qs.qpos**2) + jnp.sum(d.qvel**2)

    plain = jax.jit(jax.grad(lambda a: loss(control_step, a)))(actions)
    remat = jax.jit(jax.grad(lambda a: loss(remat_control_step, a)))(actions)
    assert np.all(np.abs(np.asarray(plain)) > 0)
    np.testing.assert_allclose(np.asarray(remat), np.asarray(plain), rtol=1e-9, atol=1e-12)


def test_the_simulators_gradient_recomputes_each_control_step() -> None:
    """The value_and_grad it compiles keeps one state per control step and recomputes the rest
    (`remat_control_step`): without it a kitchen gradient needed 2-3x the memory."""
    import jax

    task = get_task("open_door")
    sim = get_simulator(task)
    actions = jax.numpy.asarray(load_source(task).actuator_targets)
    traced = str(jax.make_jaxpr(sim._value_and_grad._jit)(actions, sim.point(np.zeros(6)), sim._q0))
    assert "remat" in traced
