"""The Franka Kitchen tasks: their scenes made from the installed benchmark, their gripper
demonstrations judged by both judges, the benchmark's own rule, and transfers to held-out Δs."""

import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from ros_difftransfer import kitchen
from ros_difftransfer.demos import load_source, make_demo
from ros_difftransfer.scene import load_model, scene_facts, visual_model
from ros_difftransfer.tasks import DEG, FRANKA_KITCHEN, KITCHEN_TASKS, get_task, validate_delta
from ros_difftransfer.verify import replay


def test_the_scene_is_read_from_the_installed_package_not_the_repository() -> None:
    path = kitchen.model_path()
    assert path.name == "kitchen_env_model.xml" and "site-packages" in str(path) and path.is_file()
    assert get_task("kitchen_microwave").scene_path == path


@pytest.mark.parametrize("name", KITCHEN_TASKS)
def test_goal_and_threshold_are_the_benchmarks(name: str) -> None:
    task = get_task(name)
    _, goals, threshold = kitchen.benchmark_rule()
    goal = float(goals[task.benchmark][0])  # the element's own joint comes first
    assert math.isclose(task.from_unit(task.goal), goal, abs_tol=1e-5)
    assert math.isclose(task.from_unit(task.success_threshold), threshold, abs_tol=1e-5)


@pytest.mark.parametrize("name", KITCHEN_TASKS)
def test_the_simulated_scene_is_the_franka_with_gravity_and_frictional_contact_pairs_only(name: str) -> None:
    task = get_task(name)
    m = load_model(task)
    assert task.robot.joints == FRANKA_KITCHEN.joints and m.nu == 9 and len(task.home) == 9
    assert [m.joint(m.actuator_trnid[i, 0]).name for i in range(m.nu)] == task.joint_names
    assert m.opt.gravity[2] == pytest.approx(-9.81)
    assert not np.any(m.geom_contype) and not np.any(m.geom_conaffinity)  # nothing collides but the pairs
    robot = {m.body(b).id for b in ("panda0_leftfinger", "panda0_rightfinger", "panda0_link7")}
    element = {b for b in range(m.nbody) if m.body(b).name in kitchen.contact_bodies(task)}
    for p in range(m.npair):
        bodies = {int(m.geom_bodyid[m.pair_geom1[p]]), int(m.geom_bodyid[m.pair_geom2[p]])}
        assert bodies & robot and bodies & element
        assert m.pair_dim[p] >= 3 and m.pair_friction[p, 0] > 0
    kinds = {int(m.geom_type[m.pair_geom2[p]]) for p in range(m.npair)}
    assert int(mujoco.mjtGeom.mjGEOM_CYLINDER) not in kinds  # MJX's box-cylinder pair does not exist
    free = {m.joint(j).name for j in range(m.njnt)} - set(task.joint_names)
    assert free == set(task.kitchen.joints) and task.object_joint in free
    assert visual_model(task).nq == m.nq and visual_model(task).ngeom > m.ngeom


@pytest.mark.parametrize(("name", "struck"), [("kitchen_light_switch", "knob 2"), ("kitchen_knob", "lightswitchroot")])
def test_the_fingertips_touch_the_neighbours_a_transfer_struck_in_the_benchmark(name: str, struck: str) -> None:
    """Traced replays: a light switch transfer's fingers struck knob 2 beside the switch, a knob
    transfer's the light switch above the knob. Both are neighbours now, touched by the four
    tip capsules of each finger and not by the hand's boxes; the element keeps every pad."""
    task = get_task(name)
    assert struck in kitchen.neighbours(task.kitchen.contact, task.kitchen.near)
    m = load_model(task)
    by_body: dict[str, set[str]] = {}
    for p in range(m.npair):
        pad, part = m.geom(int(m.pair_geom1[p])), int(m.geom_bodyid[m.pair_geom2[p]])
        by_body.setdefault(m.body(part).name, set()).add(pad.name)
    assert len(by_body[struck]) == 2 * len(kitchen.TIP_PADS)
    assert not any(h in by_body[struck] for h in kitchen.HAND_MESHES)
    assert len(by_body[task.kitchen.contact[0]]) > len(by_body[struck])
    assert kitchen.neighbours(task.kitchen.contact, 0.0) == ()


@pytest.mark.parametrize("name", KITCHEN_TASKS)
def test_the_scene_keeps_the_benchmarks_masses(name: str) -> None:
    task = get_task(name)
    ours, theirs = load_model(task), mujoco.MjModel.from_xml_path(str(kitchen.model_path()))
    for b in range(1, ours.nbody):
        name_b = ours.body(b).name
        if name_b.startswith("_"):
            continue
        np.testing.assert_allclose(ours.body(name_b).mass, theirs.body(name_b).mass)
        np.testing.assert_allclose(ours.body(name_b).inertia, theirs.body(name_b).inertia)


@pytest.mark.parametrize("name", KITCHEN_TASKS)
def test_the_demonstration_passes_both_judges_at_the_source(name: str) -> None:
    task = get_task(name)
    source = load_source(task)
    np.testing.assert_allclose(source.actuator_targets, make_demo(task), atol=1e-9)  # the bag is the script's
    rep = replay(task, source.actuator_targets, np.zeros(6))
    assert rep.success, rep.distance
    verdict = kitchen.judge(task, source.actuator_targets, np.zeros(6), scene_facts(name).control_dt)
    assert verdict.success and verdict.distance < verdict.threshold


def test_the_benchmark_judge_fails_a_robot_that_does_nothing() -> None:
    task = get_task("kitchen_slide_cabinet")
    still = np.tile(task.home, (task.steps, 1))
    verdict = kitchen.judge(task, still, np.zeros(6), scene_facts(task.name).control_dt)
    assert not verdict.success and verdict.distance == pytest.approx(0.37, abs=0.01)
    assert kitchen.benchmark_model(task, np.zeros(6)).nq == 30  # the unmodified model: every element


def test_the_benchmark_judge_names_the_bodies_the_robot_strikes() -> None:
    """A posture with the third joint 0.6 rad past the knob's home puts the forearm into the
    kettle: the verdict names it; the home posture strikes nothing."""
    task = get_task("kitchen_knob")
    dt = scene_facts(task.name).control_dt
    leaning = np.array(task.home, float)
    leaning[2] += 0.6
    hit = kitchen.judge(task, np.tile(leaning, (3, 1)), np.zeros(6), dt, robot_q0=leaning)
    assert hit.touched == ("kettleroot",)
    still = kitchen.judge(task, np.tile(task.home, (3, 1)), np.zeros(6), dt)
    assert still.touched == ()


def test_the_benchmark_judge_moves_the_element_by_the_delta() -> None:
    task = get_task("kitchen_microwave")
    m0, m1 = kitchen.benchmark_model(task, np.zeros(6)), kitchen.benchmark_model(task, [0.02, -0.01, 0, 0, 0, 0.1])
    b = m0.body(task.base_body).id
    np.testing.assert_allclose(m1.body_pos[b] - m0.body_pos[b], [0.02, -0.01, 0.0])
    assert not np.allclose(m1.body_quat[b], m0.body_quat[b])


@pytest.mark.parametrize("name", KITCHEN_TASKS)
def test_a_delta_outside_the_bounds_is_refused_with_one_line_naming_the_bound(name: str) -> None:
    task = get_task(name)
    with pytest.raises(ValueError, match="dx="):
        validate_delta(task, [task.bounds_high[0] + 0.01, 0, 0, 0, 0, 0])
    out = subprocess.run([sys.executable, "-m", "ros_difftransfer.cli", "transfer", "--task", name, "--delta",
                          "0", "0", "0", "0", "0", str(task.bounds_high[5] + DEG)], capture_output=True, text=True)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1 and "dyaw=" in lines[0], out.stderr


#: Measured (kitchen.judge_chain on this run): the scene passes it, the benchmark does not; at the
#: benchmark's 2 ms step the scene's distance rises from 0.01 to 0.28 rad and with the hand's
#: meshes for its boxes it fails (0.37), as the benchmark does (0.39, threshold 0.3).
_JUDGES_PART = {"kitchen_light_switch": "the scene's 8 ms step and the hand's boxes: the benchmark fails it"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.xfail(reason=_JUDGES_PART[n], strict=True))
                                  if n in _JUDGES_PART else n for n in KITCHEN_TASKS])
def test_a_transfer_to_a_small_held_out_delta_passes_both_judges(name: str) -> None:
    """The default method to half the task's default target: the project's C replay and the
    benchmark's own rule on its unmodified model both pass the transferred actions."""
    from ros_difftransfer.run import run_transfer

    task = get_task(name)
    target = 0.5 * np.asarray(task.hard_target)
    run = run_transfer(name, target, seed=0, write_bag=False)
    assert run.success and run.distance <= task.success_threshold, run.reason
    assert run.benchmark == task.benchmark and run.benchmark_success, run.benchmark_distance
    again = kitchen.judge(task, run.actions, target, scene_facts(name).control_dt)
    assert again.success and again.distance == pytest.approx(run.benchmark_distance)


@pytest.mark.parametrize("name", KITCHEN_TASKS)
def test_the_robot_reaches_the_handle_at_the_bounds_corners(name: str) -> None:
    """Two opposite corners of the task's bounds (all 64 in the slow run) pass the reachability
    check that chose them; a handle moved 30 cm away and 30 cm up, out of the arm's reach, does not."""
    task = get_task(name)
    low, high = task.bounds
    for corner in kitchen.corners(low, high)[[0, 63]]:
        assert kitchen.reach_problem(task, corner) == "", corner
    far = np.array([0.0, 0.3, 0.3, 0.0, 0.0, 0.0])
    assert "misses the handle" in kitchen.reach_problem(task, far)


@pytest.mark.slow
@pytest.mark.parametrize("name", KITCHEN_TASKS)
def test_the_robot_reaches_the_handle_at_every_corner_of_the_bounds(name: str) -> None:
    task = get_task(name)
    assert not [c for c in kitchen.corners(*task.bounds) if kitchen.reach_problem(task, c)]


@pytest.mark.parametrize("name", KITCHEN_TASKS)
def test_the_judge_chain_ends_where_the_benchmark_is(name: str) -> None:
    """With the scene's changes undone (its step, the hand's boxes, the pairs) the demonstration's
    replay is the benchmark's to within what removing the other elements' joints leaves."""
    task = get_task(name)
    chain = kitchen.judge_chain(task, load_source(task).actuator_targets, np.zeros(6), scene_facts(name).control_dt)
    assert list(chain) == list(kitchen.CHAIN)
    assert all(stage["success"] for stage in chain.values())
    assert all(stage["touched"] == [] for stage in chain.values())  # the demonstration strikes no neighbour
    assert chain["every contact"]["distance"] == pytest.approx(chain["benchmark"]["distance"], abs=0.01)


def test_the_deciding_change_is_the_first_stage_with_the_benchmarks_verdict() -> None:
    def chain(*verdicts: bool) -> dict:
        return {stage: {"success": v, "distance": 0.0} for stage, v in zip(kitchen.CHAIN, verdicts)}

    assert kitchen.deciding_change(chain(True, True, True, True, True, True), own_success=True) is None
    assert kitchen.deciding_change(chain(True, True, False, False, False, False), own_success=True) == "hand meshes"
    assert kitchen.deciding_change(chain(True, False, True, False, False, False), own_success=True) == "benchmark step"
    assert kitchen.deciding_change(chain(False, False, False, False, False, False), own_success=True) == "rule"
    assert kitchen.deciding_change(chain(True, True, True, False, False, False), own_success=True) == "true shapes"
    assert kitchen.deciding_change(chain(True, True, True, True, False, False), own_success=True) == "every contact"
    assert kitchen.deciding_change(chain(True, True, True, True, True, False), own_success=True) == "other joints"
    assert kitchen.deciding_change(chain(True, True, True, True, True, True), own_success=False) == "rule"
    old = chain(True, True, True, True, False, False)
    del old["true shapes"]  # recorded before the stage: its next stage names both changes
    assert kitchen.deciding_change(old, own_success=True) == "every contact"
