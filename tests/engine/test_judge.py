"""Franka Kitchen's own judge: a replay in the benchmark's unmodified model, its rule, the bodies
the robot strikes, and the judge chain that says where the two judges part."""

import numpy as np
import pytest

from ros_difftransfer.engine import judge as kitchen
from ros_difftransfer.engine.demos import load_source, ready_path
from ros_difftransfer.engine.ready import touching
from ros_difftransfer.engine.scene import scene_facts
from ros_difftransfer.tasks import KITCHEN_TASKS, get_task


def test_the_benchmark_judge_fails_a_robot_that_does_nothing() -> None:
    task = get_task("kitchen_slide_cabinet")
    still = np.tile(task.home, (task.steps, 1))
    verdict = kitchen.judge(task, still, np.zeros(6), scene_facts(task).control_dt)
    assert not verdict.success and verdict.distance == pytest.approx(0.37, abs=0.01)
    assert kitchen.benchmark_model(task, np.zeros(6)).nq == 30  # the unmodified model: every element


def test_the_benchmark_judge_names_the_bodies_the_robot_strikes() -> None:
    """Held on the straight move from the start to a ready posture 3-4 rad away (the knob's
    before the start was the benchmark's), the hand is in the kettle: the verdict names it;
    the start posture strikes nothing."""
    task = get_task("kitchen_knob")
    dt = scene_facts(task).control_dt
    old = np.array([2.269, 1.179, -1.847, -2.287, -2.833, 1.487, -2.353, 0.04, 0.04])
    m = kitchen.benchmark_model(task, np.zeros(6))
    line = [task.home, *ready_path(task, old, 40)]
    inside = next(q for q in line if touching(task, m, q))
    hit = kitchen.judge(task, np.tile(inside, (3, 1)), np.zeros(6), dt, robot_q0=inside)
    assert "kettleroot" in hit.touched
    still = kitchen.judge(task, np.tile(task.home, (3, 1)), np.zeros(6), dt)
    assert still.touched == ()


def test_the_benchmark_judge_moves_the_element_by_the_delta() -> None:
    task = get_task("kitchen_microwave")
    assert task.base_body == "panda0_mount"  # the robot docked with Δs's pose error
    m0, m1 = kitchen.benchmark_model(task, np.zeros(6)), kitchen.benchmark_model(task, [0.02, -0.01, 0, 0, 0, 0.1])
    b = m0.body(task.base_body).id
    np.testing.assert_allclose(m1.body_pos[b] - m0.body_pos[b], [0.02, -0.01, 0.0])
    assert not np.allclose(m1.body_quat[b], m0.body_quat[b])


@pytest.mark.parametrize("name", KITCHEN_TASKS)
def test_the_judge_chain_ends_where_the_benchmark_is(name: str) -> None:
    """With the scene's changes undone (its step, the hand's boxes, the pairs) the demonstration's
    replay is the benchmark's to within what removing the other elements' joints leaves."""
    task = get_task(name)
    chain = kitchen.judge_chain(
        task, load_source(task).actuator_targets, np.zeros(6), scene_facts(get_task(name)).control_dt
    )
    assert list(chain) == list(kitchen.CHAIN)
    assert all(stage["success"] for stage in chain.values())
    assert all(stage["touched"] == [] for stage in chain.values())  # the demonstration strikes no neighbour
    # what the other elements' joints leave (the light's lamp, coupled to its switch: 0.07 rad)
    assert chain["every contact"]["distance"] == pytest.approx(chain["benchmark"]["distance"], abs=0.1)


def test_the_deciding_change_is_the_first_stage_with_the_benchmarks_verdict() -> None:
    def chain(*verdicts: bool) -> dict:
        return {stage: {"success": v, "distance": 0.0} for stage, v in zip(kitchen.CHAIN, verdicts, strict=True)}

    t, f = True, False
    assert kitchen.deciding_change(chain(t, t, t, t, t, t, t), own_success=True) is None
    assert kitchen.deciding_change(chain(t, t, t, f, f, f, f), own_success=True) == "hand meshes"
    assert kitchen.deciding_change(chain(t, f, t, t, f, f, f), own_success=True) == "solver iterations"
    assert kitchen.deciding_change(chain(t, t, f, t, f, f, f), own_success=True) == "benchmark step"
    assert kitchen.deciding_change(chain(f, f, f, f, f, f, f), own_success=True) == "rule"
    assert kitchen.deciding_change(chain(t, t, t, t, f, f, f), own_success=True) == "true shapes"
    assert kitchen.deciding_change(chain(t, t, t, t, t, f, f), own_success=True) == "every contact"
    assert kitchen.deciding_change(chain(t, t, t, t, t, t, f), own_success=True) == "other joints"
    assert kitchen.deciding_change(chain(t, t, t, t, t, t, t), own_success=False) == "rule"
    old = chain(t, t, t, t, t, f, f)
    del old["true shapes"]  # recorded before the stage: its next stage names both changes
    assert kitchen.deciding_change(old, own_success=True) == "every contact"
    older = chain(t, t, f, f, f, f, f)
    del older["solver iterations"]  # the step and the iterations were one stage: it counts under the step
    assert kitchen.deciding_change(older, own_success=True) == "benchmark step"
