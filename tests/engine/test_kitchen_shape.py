"""A shape task on a Franka Kitchen element (#40): the microwave's handle bar moved along its door,
toward the hinge. The scene at σ and the benchmark's own model at σ take the same edit; the source
demonstration (on the benchmark's own handle) passes there and fails at the hard target by both
judges. C engine only: no MJX model of a kitchen task is built here."""

import mujoco
import numpy as np
import pytest

from ros_difftransfer.engine import judge as kitchen_judge
from ros_difftransfer.engine import kitchen_scene, scene
from ros_difftransfer.engine.demos import load_source, make_demo
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.engine.scene import load_model, scene_facts, visual_model
from ros_difftransfer.engine.shape import grasp_at, model_at, shape_problem, visual_model_at
from ros_difftransfer.tasks import DEG, KITCHEN_SHAPE_TASKS, SHAPE_TASKS, TASK_NAMES, get_task

NAME = "kitchen_microwave_handle"
HANDLE = ("microdoorroot_col223", "microdoorroot_col224", "microdoorroot_col225")  # the bar, its two posts
DOOR = "microdoorroot_col226"


def _point(sigma: float) -> np.ndarray:
    return np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, sigma])


def _world(m: mujoco.MjModel, geom: int) -> np.ndarray:
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    return np.array(d.geom_xpos[geom])


def test_the_task_is_registered_apart_from_the_mjx_shape_tasks() -> None:
    task = get_task(NAME)
    assert NAME in TASK_NAMES and NAME in KITCHEN_SHAPE_TASKS and NAME not in SHAPE_TASKS
    assert task.kitchen is not None and task.shape_names == ("offset",) and task.dim == 7
    assert (task.shape[0].low, task.shape[0].high) == (-0.06, 0.02) and task.hard_target[6] == -0.05
    assert task.vary == () and task.bounds[1][0] == get_task("kitchen_microwave").bounds[1][0]
    assert shape_problem(task, load_model(task)) == ""


def test_the_exact_model_at_a_shape_has_the_handle_moved_by_the_effect() -> None:
    task = get_task(NAME)
    m0, m = load_model(task), model_at(task, _point(-0.05))
    for name in HANDLE:
        np.testing.assert_allclose(m.geom(name).pos - m0.geom(name).pos, [-0.05, 0.0, 0.0], atol=1e-12)
    np.testing.assert_array_equal(m.geom(DOOR).pos, m0.geom(DOOR).pos)  # the door stays
    # the scene's inertias are frozen from the benchmark's object at σ: the door's centre of mass moves
    door = m.body("microdoorroot").id
    assert m.body_ipos[door][0] < m0.body_ipos[door][0] - 1e-3
    # σ = 0 is the base task's scene, to the last bit
    base = load_model(get_task("kitchen_microwave"))
    assert model_at(task, _point(0.0)).ngeom == base.ngeom
    np.testing.assert_array_equal(model_at(task, _point(0.0)).geom_pos, base.geom_pos)


def test_the_drawn_scene_moves_the_handles_visual_geoms_with_it() -> None:
    task = get_task(NAME)
    v0, v = visual_model(task), visual_model_at(task, _point(-0.05))
    moved = [i for i in range(v0.ngeom) if not np.allclose(v.geom_pos[i], v0.geom_pos[i])]
    assert len(moved) == 6  # the bar and its posts, each drawn and colliding
    np.testing.assert_allclose(v.geom_pos[moved] - v0.geom_pos[moved], np.tile([-0.05, 0.0, 0.0], (6, 1)), atol=1e-12)


def test_the_benchmarks_model_at_a_shape_has_the_handle_moved_the_same_way() -> None:
    task = get_task(NAME)
    full = kitchen_scene.unmodified_model()
    bench = kitchen_judge.benchmark_model(task, _point(-0.05))
    moved = [i for i in range(full.ngeom) if not np.allclose(bench.geom_pos[i], full.geom_pos[i])]
    assert moved == [220, 221, 222, 223, 224, 225]  # the bar and its posts, drawn and colliding
    np.testing.assert_allclose(bench.geom_pos[moved] - full.geom_pos[moved], np.tile([-0.05, 0, 0], (6, 1)), atol=1e-12)
    assert bench.nbody == full.nbody and bench.ngeom == full.ngeom and bench.nq == full.nq  # nothing else changes
    # the benchmark's handle is where the scene's is, in the world
    m = model_at(task, _point(-0.05))
    for name, index in zip(HANDLE, (223, 224, 225), strict=True):
        np.testing.assert_allclose(_world(m, m.geom(name).id), _world(bench, index), atol=1e-9)
    # Δs alone (six values) and σ = 0 are the unmodified model
    np.testing.assert_array_equal(kitchen_judge.benchmark_model(task, np.zeros(6)).geom_pos, full.geom_pos)
    np.testing.assert_array_equal(kitchen_judge.benchmark_model(task, _point(0.0)).geom_pos, full.geom_pos)


def test_the_judge_chains_models_carry_the_shape() -> None:
    task = get_task(NAME)
    models = kitchen_judge._chain_models(task, (-0.05,))
    base = kitchen_judge._chain_models(task)
    for stage, m in models.items():
        bar = m.geom(HANDLE[0]).id
        shift = m.geom_pos[bar] - base[stage].geom_pos[bar]
        np.testing.assert_allclose(shift, [-0.05, 0, 0], atol=1e-12, err_msg=stage)


def test_the_shape_never_reads_the_benchmarks_model_outside_the_judge(monkeypatch: pytest.MonkeyPatch) -> None:
    def gone() -> None:
        raise AssertionError("the benchmark's unmodified model was read")

    for module in (kitchen_scene, kitchen_judge):
        monkeypatch.setattr(module, "unmodified_model", gone)
        monkeypatch.setattr(module, "unmodified_spec", gone)
    scene.clear_caches()
    task = get_task(NAME)
    try:
        assert model_at(task, _point(-0.03)).geom(HANDLE[0]).pos[0] == pytest.approx(0.475 - 0.03)
        assert visual_model_at(task, _point(-0.03)).ngeom > load_model(task).ngeom
    finally:
        scene.clear_caches()


def test_the_grasp_follows_the_handle_and_the_source_stays_on_the_original() -> None:
    task = get_task(NAME)
    assert task.grasp is not None
    moved = grasp_at(task, [-0.05])
    assert moved.grasp is not None
    np.testing.assert_allclose(np.subtract(moved.grasp.position, task.grasp.position), [-0.05, 0.0, 0.0])
    assert grasp_at(task, [0.0]) is task
    # the source demonstration is the base task's: the same script on the same scene (σ = 0)
    source = load_source(task).actuator_targets
    np.testing.assert_array_equal(source, load_source(get_task("kitchen_microwave")).actuator_targets)
    np.testing.assert_allclose(make_demo(task), source, atol=1e-9)


def test_the_source_passes_on_its_handle_and_fails_at_the_hard_target_by_both_judges() -> None:
    """Measured: at σ = 0 the door swings to 46.7° (scene) and 0.81 rad (benchmark, goal 0.75);
    with the handle 5 cm nearer the hinge the fingers close beside the bar and the door stays
    (scene 1.8°, benchmark 0.08 rad)."""
    task = get_task(NAME)
    source = load_source(task).actuator_targets
    dt = scene_facts(task).control_dt
    ok, off = replay(task, source, _point(0.0)), replay(task, source, np.asarray(task.hard_target))
    assert ok.success and not off.success
    assert abs(off.object_joint[-1]) < 3 * DEG < 40 * DEG < abs(ok.object_joint[-1])
    bench_ok = kitchen_judge.judge(task, source, _point(0.0), dt)
    bench_off = kitchen_judge.judge(task, source, np.asarray(task.hard_target), dt)
    assert bench_ok.success and not bench_off.success
    assert abs(bench_off.state[0]) < 0.15 < 0.7 < abs(bench_ok.state[0])


def test_a_demonstration_on_the_moved_handle_passes_at_the_low_bound() -> None:
    """What chose the low bound (-6 cm): the grasp moved with the handle is still reached, and its
    scripted demonstration passes both judges on that handle."""
    task = get_task(NAME)
    point = _point(task.shape[0].low)
    actions = make_demo(grasp_at(task, [task.shape[0].low]))
    assert replay(task, actions, point).success
    assert kitchen_judge.judge(task, actions, point, scene_facts(task).control_dt).success
