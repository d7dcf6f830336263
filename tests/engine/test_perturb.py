"""The perturbation sweep: seeded draws, each perturbation changing only the model fields it claims,
the physics step that keeps the control period, and sweeps of committed source bags whose sample 0
is the plain replay (and, for a kitchen task, the benchmark's judge)."""

import math

import mujoco
import numpy as np
import pytest

from ros_difftransfer.bags import read_actions
from ros_difftransfer.engine import perturb
from ros_difftransfer.engine.judge import benchmark_model, judge
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.engine.scene import control_dt, load_model
from ros_difftransfer.tasks import get_task
from ros_difftransfer.tasks.paths import BAGS_DIR

KEYS = ["world", "link", "lid"]

#: What `mj_setConst` derives from the masses (a mass perturbation recomputes them as a compiler would).
MASS_DERIVED = {
    "actuator_acc0",
    "body_invweight0",
    "body_subtreemass",
    "dof_M0",
    "dof_invweight0",
    "light_poscom0",
    "cam_poscom0",
}


def _changed(a: mujoco.MjModel, b: mujoco.MjModel) -> set[str]:
    """The numeric array fields of two models (and `opt.timestep`) that differ."""
    out = {"opt.timestep"} if a.opt.timestep != b.opt.timestep else set()
    for name in dir(a):
        x = getattr(a, name) if not name.startswith("_") else None
        if isinstance(x, np.ndarray) and x.dtype.kind in "fiu" and not np.array_equal(x, getattr(b, name)):
            out.add(name)
    return out


def test_the_same_seed_draws_the_same_perturbations_and_another_seed_others() -> None:
    one, again, other = perturb.draw(8, 3, KEYS), perturb.draw(8, 3, KEYS), perturb.draw(8, 4, KEYS)
    assert one == again and one[1:] != other[1:]
    assert one[0] == other[0] == perturb.Perturbation()  # sample 0: unperturbed
    assert perturb.draw(4, 3, KEYS) == one[:4]  # a shorter sweep is the start of a longer one
    assert len({p.friction for p in one[1:]}) == 7  # each sample draws its own
    r = perturb.Ranges()
    for p in one[1:]:
        assert r.friction[0] <= p.friction <= r.friction[1] and r.gain[0] <= p.gain <= r.gain[1]
        assert r.timestep[0] <= p.timestep <= r.timestep[1]
        assert [k for k, _ in p.masses] == KEYS and all(r.mass[0] <= f <= r.mass[1] for _, f in p.masses)
        assert np.all(np.abs(p.pose) <= np.asarray(r.pose)) and np.any(np.asarray(p.pose) != 0)


@pytest.mark.parametrize("n, seed, words", [(0, 0, "N >= 1"), (-3, 0, "N >= 1"), (4, -1, "seed"), (2.5, 0, "N >= 1")])
def test_a_sweep_refuses_no_samples_and_a_negative_seed(n: int, seed: int, words: str) -> None:
    with pytest.raises(ValueError, match=words):
        perturb.draw(n, seed, KEYS)


def test_the_ranges_refuse_a_factor_range_that_is_no_range() -> None:
    with pytest.raises(ValueError, match="friction"):
        perturb.Ranges(friction=(1.3, 0.7))
    with pytest.raises(ValueError, match="pose"):
        perturb.Ranges(pose=(0.003,) * 3)


@pytest.mark.parametrize("name", ["close_grill", "kitchen_slide_cabinet"])
def test_each_perturbation_changes_only_the_fields_it_claims(name: str) -> None:
    task = get_task(name)
    m0, period = load_model(task), control_dt(task)
    keys = [perturb.body_key(m0, b) for b in range(m0.nbody)]
    masses = tuple((k, 1.1 + 0.01 * i) for i, k in enumerate(keys))

    m, k = perturb.apply(m0, perturb.Perturbation(), period)
    assert _changed(m0, m) == set() and k == task.substeps  # no perturbation: the model as it is

    m, _ = perturb.apply(m0, perturb.Perturbation(friction=1.25), period)
    assert _changed(m0, m) == {"geom_friction", "pair_friction"}
    np.testing.assert_array_equal(m.geom_friction[:, 0], 1.25 * m0.geom_friction[:, 0])
    np.testing.assert_array_equal(m.geom_friction[:, 1:], m0.geom_friction[:, 1:])
    np.testing.assert_array_equal(m.pair_friction[:, :2], 1.25 * m0.pair_friction[:, :2])  # a pair's own
    np.testing.assert_array_equal(m.pair_friction[:, 2:], m0.pair_friction[:, 2:])

    m, _ = perturb.apply(m0, perturb.Perturbation(masses=masses), period)
    assert {"body_mass", "body_inertia"} <= _changed(m0, m) <= {"body_mass", "body_inertia"} | MASS_DERIVED
    f = np.array([f for _, f in masses])
    np.testing.assert_allclose(m.body_mass, f * m0.body_mass, rtol=1e-15)
    np.testing.assert_allclose(m.body_inertia, f[:, None] * m0.body_inertia, rtol=1e-15)

    m, _ = perturb.apply(m0, perturb.Perturbation(gain=0.9), period)
    assert _changed(m0, m) == {"actuator_gainprm", "actuator_biasprm"}
    np.testing.assert_allclose(m.actuator_gainprm[:, 0], 0.9 * m0.actuator_gainprm[:, 0])
    np.testing.assert_array_equal(m.actuator_gainprm[:, 0], -m.actuator_biasprm[:, 1])  # still a position servo
    np.testing.assert_array_equal(m.actuator_biasprm[:, 2:], m0.actuator_biasprm[:, 2:])  # kv as it was

    m, _ = perturb.apply(m0, perturb.Perturbation(timestep=1.15), period)
    assert _changed(m0, m) == {"opt.timestep"} and m.opt.timestep == pytest.approx(1.15 * m0.opt.timestep)

    m, _ = perturb.apply(m0, perturb.Perturbation(pose=(0.003, 0, 0, 0, 0, 0.01)), period)
    assert _changed(m0, m) == set()  # the pose is an offset to Δs: the replay moves the base


def test_the_gain_perturbation_leaves_actuators_that_are_no_position_servo() -> None:
    m0 = mujoco.MjModel.from_xml_string(
        """<mujoco><worldbody><body><joint name="a" type="hinge"/><joint name="b" type="hinge"/>
        <geom size="0.1" mass="1"/></body></worldbody>
        <actuator><position joint="a" kp="50"/><motor joint="b" gear="2"/></actuator></mujoco>"""
    )
    assert list(perturb.position_servos(m0)) == [0]
    m, _ = perturb.apply(m0, perturb.Perturbation(gain=1.1), 0.002)
    assert m.actuator_gainprm[0, 0] == pytest.approx(55.0) and m.actuator_biasprm[0, 1] == pytest.approx(-55.0)
    np.testing.assert_array_equal(m.actuator_gainprm[1], m0.actuator_gainprm[1])


@pytest.mark.parametrize("step, substeps", [(0.01, 1), (0.008, 5), (0.002, 20)])
def test_the_step_perturbation_keeps_the_control_period_as_near_as_whole_steps_can(step: float, substeps: int) -> None:
    """The paper scenes (10 ms, 1 substep), a kitchen scene (8 ms x 5) and the benchmark's model (2 ms)."""
    period = step * substeps
    assert perturb.substeps_for(period, step) == substeps
    for factor in np.linspace(*perturb.TIMESTEP, 41):
        dt = step * factor
        k = perturb.substeps_for(period, dt)
        assert k >= 1 and abs(k * dt - period) <= dt / 2 + 1e-12
        assert all(abs(j * dt - period) >= abs(k * dt - period) - 1e-12 for j in range(1, 3 * substeps + 2))


def test_replay_in_a_given_model_leaves_it_as_it_is_and_reproduces_the_plain_replay() -> None:
    task = get_task("close_grill")
    rec = read_actions(BAGS_DIR / "close_grill_source")
    m = load_model(task)
    body = m.body(task.base_body).id
    pos = np.array(m.body_pos[body])
    delta = np.array([0.01, -0.01, 0, 0, 0, 0.05])
    own = replay(task, rec.actuator_targets, delta)
    given = replay(task, rec.actuator_targets, delta, model=m, substeps=task.substeps)
    np.testing.assert_array_equal(given.object_joint, own.object_joint)
    np.testing.assert_array_equal(m.body_pos[body], pos)
    soft, _ = perturb.apply(m, perturb.Perturbation(gain=0.5), control_dt(task))
    assert replay(task, rec.actuator_targets, delta, model=soft).distance != own.distance  # the model is used
    twice = replay(task, rec.actuator_targets, delta, model=m, substeps=2 * task.substeps)
    assert twice.distance != own.distance  # and the substeps


def test_a_sweep_of_the_source_bag_holds_the_nominal_replay_and_is_seeded() -> None:
    task = get_task("close_grill")
    rec = read_actions(BAGS_DIR / "close_grill_source")
    args = (task, rec.actuator_targets, rec.delta)
    kw = {"robot_q0": rec.initial_qpos, "robot_qd0": rec.initial_qvel}
    sweep = perturb.sweep(*args, 4, 7, **kw)
    plain = replay(task, rec.actuator_targets, rec.delta, rec.initial_qpos, rec.initial_qvel)
    assert sweep.nominal.distance == plain.distance and sweep.nominal.success == plain.success
    assert len(sweep.samples) == 4 and sweep.benchmark is None and sweep.benchmark_success_rate is None
    assert 0.0 <= sweep.success_rate <= 1.0 and sweep.rate == sweep.success_rate
    s = sweep.summary()
    assert s["distance"]["min"] <= plain.distance <= s["distance"]["max"]
    assert s["distance"]["min"] <= s["distance"]["p10"] <= s["distance"]["median"] <= s["distance"]["max"]
    assert len({x.distance for x in sweep.samples}) == 4  # every sample is another world
    assert {x.control_dt for x in sweep.samples[1:]} != {control_dt(task)}  # the step changed the period (1 substep)
    again, other = perturb.sweep(*args, 4, 7, **kw), perturb.sweep(*args, 4, 8, **kw)
    assert [x.distance for x in again.samples] == [x.distance for x in sweep.samples]
    assert [x.distance for x in other.samples][1:] != [x.distance for x in sweep.samples][1:]
    rows = sweep.rows()
    assert [r["sample"] for r in rows] == [0, 1, 2, 3] and rows[0]["friction"] == 1.0
    assert {"masses", "gain", "pose", "timestep", "distance", "success", "control_dt"} <= set(rows[1])
    assert sweep.passes(0.0) == plain.success and not sweep.passes(1.01)
    assert "success rate" in sweep.describe()


def test_a_kitchen_sweep_judges_each_sample_by_the_benchmark_in_its_perturbed_model() -> None:
    task = get_task("kitchen_slide_cabinet")
    rec = read_actions(BAGS_DIR / "kitchen_slide_cabinet_source")
    sweep = perturb.sweep(task, rec.actuator_targets, rec.delta, 2, 0, robot_q0=rec.initial_qpos)
    own = judge(task, rec.actuator_targets, rec.delta, control_dt(task), rec.initial_qpos)
    assert sweep.nominal.benchmark_distance == own.distance and sweep.nominal.benchmark_success == own.success
    plain = replay(task, rec.actuator_targets, rec.delta, rec.initial_qpos)
    assert sweep.nominal.distance == plain.distance
    assert sweep.benchmark == "slide cabinet" and 0.0 <= sweep.benchmark_success_rate <= 1.0
    assert sweep.rate == sweep.benchmark_success_rate  # the benchmark's verdict is the one that counts
    one = sweep.samples[1]
    assert one.benchmark_distance != own.distance
    bench = benchmark_model(task, rec.delta)
    steps = one.benchmark_control_dt / (bench.opt.timestep * one.perturbation.timestep)
    assert steps == pytest.approx(round(steps)) and math.isclose(one.benchmark_control_dt, 0.04, rel_tol=0.03)
    keys = {k for k, _ in one.perturbation.masses}  # one factor for every body of both models
    assert {perturb.body_key(bench, b) for b in range(bench.nbody)} <= keys
    scene = load_model(task)
    assert {perturb.body_key(scene, b) for b in range(scene.nbody)} <= keys
    assert sweep.summary()["benchmark_distance"]["min"] <= own.distance
