"""σ in the MJX rollout: the traced model at σ has the exact model's geometry, and a new σ does
not recompile."""

import contextlib
import io

import numpy as np
import pytest

with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx

from ros_difftransfer.engine.shape import shape_map, shape_model
from ros_difftransfer.sim.simulator import TracedShape, get_simulator, shape_object
from ros_difftransfer.tasks import SHAPE_TASKS, get_task


@pytest.mark.parametrize("name", SHAPE_TASKS)
def test_the_traced_model_at_sigma_has_the_c_models_geometry(name: str) -> None:
    import mujoco

    task = get_task(name)
    m0 = mujoco.MjModel.from_xml_path(str(task.scene_path))
    mx = mjx.put_model(m0)
    traced = TracedShape.of(shape_map(task), mx)
    k = len(task.shape)
    for sigma in (np.array([p.high for p in task.shape]), np.array([0.3 * p.low for p in task.shape]), np.zeros(k)):
        got, exact = shape_object(traced, mx, sigma), shape_model(task, sigma)
        for field in ("geom_pos", "geom_size", "body_pos"):
            assert np.allclose(np.asarray(getattr(got, field)), getattr(exact, field), atol=1e-12), (field, sigma)
        q = np.asarray(got.body_iquat)
        assert np.allclose(np.linalg.norm(q, axis=1), 1.0)


def test_a_rollout_at_another_shape_moves_the_drawer_less_and_does_not_recompile() -> None:
    from ros_difftransfer.engine.demos import load_source
    from ros_difftransfer.engine.replay import replay

    task = get_task("open_drawer_handle")
    sim = get_simulator(task)
    actions = load_source(task).actuator_targets
    source = sim.rollout(actions, np.zeros(9))
    sizes = sim.jit_cache_sizes()
    far_point = np.array([0, 0, 0, 0, 0, 0, 0.08, 0.0, 0.0])
    far = sim.rollout(actions, far_point)
    assert sim.jit_cache_sizes() == sizes
    assert np.isclose(sim.rollout(actions, np.zeros(6)).loss, source.loss)  # Δs alone: the source shape
    c_far = replay(task, actions, far_point).object_joint[-1]
    assert far.object_joint[-1] < source.object_joint[-1] - 0.05
    assert abs(far.object_joint[-1] - c_far) < 0.005  # MJX on the mapped model as C on the exact one
