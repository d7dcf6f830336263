"""A task's object at another shape in the C engine: the exact model compiled from the edited
spec, the affine map the MJX rollout uses, and a scene's check of the shape effects."""

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from ros_difftransfer.engine.replay import replay
from ros_difftransfer.engine.scene import load_model
from ros_difftransfer.engine.shape import GEOMETRY_FIELDS, model_at, shape_map, shape_model, sigma_of
from ros_difftransfer.engine.task_files import load_task_file
from ros_difftransfer.tasks import ASSETS_DIR, SHAPE_TASKS, TaskFileError, get_task


def _tensor(m, b: int) -> np.ndarray:
    import mujoco

    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, m.body_iquat[b] / np.linalg.norm(m.body_iquat[b]))
    r = r.reshape(3, 3)
    return r @ np.diag(m.body_inertia[b]) @ r.T


def test_the_drawer_at_a_standoff_has_its_handle_moved_its_posts_stretched_and_another_inertia() -> None:
    task = get_task("open_drawer_handle")
    m0, m = load_model(task), shape_model(task, [0.08, 0.04, 0.0])
    handle, post = m0.geom("drawer_middle_handle").id, m0.geom("handle_post_left").id
    assert np.allclose(m.geom_pos[handle] - m0.geom_pos[handle], [-0.08, 0, 0], atol=1e-12)
    assert np.isclose(m.geom_size[handle, 1] - m0.geom_size[handle, 1], 0.02, atol=1e-12)
    assert np.allclose(m.geom_size[post] - m0.geom_size[post], [0.04, 0, 0], atol=1e-12)
    assert np.allclose(m.geom_pos[post] - m0.geom_pos[post], [-0.04, 0.02, 0], atol=1e-12)
    drawer = m0.body("drawer_middle").id
    assert np.isclose(m.body_mass[drawer], m0.body_mass[drawer])  # the geoms' masses are given
    assert m.body_ipos[drawer, 0] < m0.body_ipos[drawer, 0] - 1e-4  # the handle's mass moved out
    assert not np.allclose(_tensor(m, drawer), _tensor(m0, drawer), atol=1e-7)


def test_the_source_shape_compiled_from_the_spec_is_the_scene() -> None:
    task = get_task("open_drawer_handle")
    m0 = load_model(task)
    m = shape_model(task, [1e-15, 0.0, 0.0])  # compiled from the spec, fromto turned into pos and size
    for field in ("geom_pos", "geom_size", "body_inertia", "body_ipos", "body_mass"):
        assert np.allclose(getattr(m, field), getattr(m0, field), atol=1e-12), field
    assert model_at(task, np.zeros(9)).nbody == m0.nbody and model_at(task, np.zeros(6)).ngeom == m0.ngeom


def test_a_wider_door_keeps_its_hinge_and_moves_its_free_edge_and_handle_out() -> None:
    task = get_task("open_door_width")
    m0, m = load_model(task), shape_model(task, [0.2, 0.0])
    door, handle, panel = m0.body("door").id, m0.geom("door_handle").id, m0.geom("door_panel").id
    assert np.allclose(m.body_pos[door], m0.body_pos[door])  # the hinge stays
    edge0 = m0.geom_pos[panel, 1] - m0.geom_size[panel, 1]
    assert np.isclose(m.geom_pos[panel, 1] - m.geom_size[panel, 1], edge0 - 0.2)  # the free edge 20 cm out
    assert np.isclose(m.geom_pos[panel, 1] + m.geom_size[panel, 1], m0.geom_pos[panel, 1] + m0.geom_size[panel, 1])
    assert np.isclose(m.geom_pos[handle, 1], m0.geom_pos[handle, 1] - 0.2)
    assert not np.allclose(_tensor(m, door), _tensor(m0, door), atol=1e-6)


def test_a_taller_door_reaches_lower_under_the_same_top() -> None:
    task = get_task("open_door_width")
    m0, m = load_model(task), shape_model(task, [0.0, -0.4])
    panel = m0.geom("door_panel").id
    top = m0.geom_pos[panel, 2] + m0.geom_size[panel, 2]
    assert np.isclose(m.geom_pos[panel, 2] + m.geom_size[panel, 2], top)
    assert np.isclose(m.geom_size[panel, 2], m0.geom_size[panel, 2] - 0.2)  # 40 cm shorter


@pytest.mark.parametrize("name", SHAPE_TASKS)
def test_the_affine_map_is_exact_at_the_source_and_at_each_bound_and_its_geometry_everywhere(name: str) -> None:
    task = get_task(name)
    sm = shape_map(task)
    k = len(task.shape)
    at0, m0 = sm.at(np.zeros(k)), load_model(task)
    for field, value in at0.items():
        assert np.allclose(value, getattr(m0, field), atol=1e-12), field
    for i, p in enumerate(task.shape):
        far = p.high if abs(p.high) >= abs(p.low) else p.low  # the bound the map's slopes go to
        for value, exact_inertia in ((far, True), (0.5 * p.low + 0.25 * p.high, False)):
            sigma = np.zeros(k)
            sigma[i] = value
            mapped, exact = sm.at(sigma), shape_model(task, sigma)
            for field in (f for f in GEOMETRY_FIELDS if f in mapped):
                assert np.allclose(mapped[field], getattr(exact, field), atol=1e-12), (field, value)
            if exact_inertia:
                assert np.allclose(mapped["body_ipos"], exact.body_ipos, atol=1e-12)
                q = mapped["body_iquat"] / np.linalg.norm(mapped["body_iquat"], axis=1, keepdims=True)
                for b in range(exact.nbody):
                    mine = _tensor(type("M", (), {"body_iquat": q, "body_inertia": mapped["body_inertia"]}), b)
                    assert np.allclose(mine, _tensor(exact, b), atol=1e-12), (b, value)


def test_the_source_actions_fail_a_far_standoff_when_replayed_on_its_exact_model() -> None:
    from ros_difftransfer.engine.demos import load_source

    task = get_task("open_drawer_handle")
    actions = load_source(task).actuator_targets
    assert replay(task, actions, np.zeros(9)).success
    far = replay(task, actions, [0, 0, 0, 0, 0, 0, 0.08, 0, 0])
    assert not far.success and far.distance > 0.05  # the fingertip pulls the far handle 8 cm short


def test_an_effect_on_a_geom_the_scene_lacks_is_refused_naming_the_parameter(tmp_path: Path) -> None:
    for f in ASSETS_DIR.glob("*.xml"):
        shutil.copy(f, tmp_path / f.name)
    doc = yaml.safe_load((ASSETS_DIR / "open_drawer_handle.yaml").read_text())
    doc["shape"]["length"]["effects"][0]["geom"] = "drawer_handel"
    path = tmp_path / "t.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(TaskFileError, match=r"field 'shape.length': the scene has no geom 'drawer_handel' \(its geoms"):
        load_task_file(path)


def test_a_task_points_sigma_is_its_values_after_delta_s_and_zero_for_delta_s_alone() -> None:
    task = get_task("open_drawer_handle")
    k = len(task.shape)
    sigma = np.arange(1, k + 1) / 100
    assert sigma_of(task, np.concatenate([np.full(6, 0.5), sigma])) == tuple(sigma)
    assert sigma_of(task, np.full(6, 0.5)) == (0.0,) * k
    with pytest.raises(ValueError, match=rf"Δs and its {k} shape parameters \({6 + k} values\), got {7 + k}"):
        sigma_of(task, np.zeros(7 + k))  # one value too many is refused, never read as a shape
    with pytest.raises(ValueError, match="got 5"):
        sigma_of(task, np.zeros(5))
