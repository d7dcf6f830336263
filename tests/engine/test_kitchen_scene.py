"""The Franka Kitchen tasks' scenes: made from the installed benchmark, the Franka with gravity and
frictional contact pairs only, the benchmark's masses kept, the demonstrations passing both judges."""

import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from ros_difftransfer.engine import kitchen_scene as kitchen
from ros_difftransfer.engine.demos import load_source, make_demo
from ros_difftransfer.engine.judge import benchmark_rule, judge
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.engine.scene import load_model, scene_facts, visual_model
from ros_difftransfer.tasks import DEG, FRANKA_KITCHEN, KITCHEN_TASKS, get_task, kitchen_model_path, validate_delta


def test_the_scene_is_read_from_the_installed_package_not_the_repository() -> None:
    path = kitchen_model_path()
    assert path.name == "kitchen_env_model.xml" and "site-packages" in str(path) and path.is_file()
    assert get_task("kitchen_microwave").scene_path == path


@pytest.mark.parametrize("name", KITCHEN_TASKS)
def test_goal_and_threshold_are_the_benchmarks(name: str) -> None:
    task = get_task(name)
    _, goals, threshold = benchmark_rule()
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
def test_the_fingers_touch_the_neighbours_a_transfer_struck_in_the_benchmark(name: str, struck: str) -> None:
    """Traced replays: a light switch transfer's fingers struck knob 2 beside the switch, a knob
    transfer's the light switch above the knob. Both are neighbours now: the knob's touched by
    the four tip capsules of each finger only; the light switch's (`guard`, its hand struck knob
    2 too) by every pad and the hand's boxes, and its element by every pad but not those boxes
    (a transfer pushed the switch with the box where the real hand misses it)."""
    task = get_task(name)
    assert struck in kitchen.neighbours(task.kitchen.contact, task.kitchen.near)
    m = load_model(task)
    by_body: dict[str, set[str]] = {}
    for p in range(m.npair):
        pad, part = m.geom(int(m.pair_geom1[p])), int(m.geom_bodyid[m.pair_geom2[p]])
        by_body.setdefault(m.body(part).name, set()).add(pad.name)
    element = by_body[task.kitchen.contact[0]]
    if task.kitchen.guard:
        assert by_body[struck] == element | set(kitchen.HAND_MESHES)
        assert not element & set(kitchen.HAND_MESHES)
    else:
        assert len(by_body[struck]) == 2 * len(kitchen.TIP_PADS)
        assert not any(h in by_body[struck] for h in kitchen.HAND_MESHES)
        assert len(element) > len(by_body[struck])
    assert kitchen.neighbours(task.kitchen.contact, 0.0) == ()


@pytest.mark.parametrize("name", KITCHEN_TASKS)
def test_the_scene_keeps_the_benchmarks_masses(name: str) -> None:
    task = get_task(name)
    ours, theirs = load_model(task), kitchen.unmodified_model()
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
    verdict = judge(task, source.actuator_targets, np.zeros(6), scene_facts(get_task(name)).control_dt)
    assert verdict.success and verdict.distance < verdict.threshold


@pytest.mark.parametrize("name", KITCHEN_TASKS)
def test_a_delta_outside_the_bounds_is_refused_with_one_line_naming_the_bound(name: str) -> None:
    task = get_task(name)
    with pytest.raises(ValueError, match="dx="):
        validate_delta(task, [task.bounds_high[0] + 0.01, 0, 0, 0, 0, 0])
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "ros_difftransfer.cli",
            "transfer",
            "--task",
            name,
            "--delta",
            "0",
            "0",
            "0",
            "0",
            "0",
            str(task.bounds_high[5] + DEG),
        ],
        capture_output=True,
        text=True,
    )
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1 and "dyaw=" in lines[0], out.stderr
