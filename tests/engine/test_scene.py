"""A task's scene facts: what the C engine's model says, computed once per task and process."""

from __future__ import annotations

import numpy as np
import pytest

from ros_difftransfer.engine import scene
from ros_difftransfer.engine.scene import scene_sha256
from ros_difftransfer.tasks import TASK_NAMES, get_task


@pytest.mark.parametrize("name", TASK_NAMES)
def test_scene_facts_are_the_models(name: str) -> None:
    task = get_task(name)
    m = scene.load_model(task)
    facts = scene.scene_facts(get_task(name))
    assert facts.control_dt == m.opt.timestep * task.substeps and facts.sha256 == scene_sha256(task)
    np.testing.assert_array_equal(facts.ctrl_low, m.actuator_ctrlrange[:, 0])
    np.testing.assert_array_equal(facts.ctrl_high, m.actuator_ctrlrange[:, 1])


def test_labelling_actions_parses_and_hashes_the_scene_once(monkeypatch: pytest.MonkeyPatch) -> None:
    from ros_difftransfer.engine.demos import action_record

    hashed = []
    real = scene.scene_sha256
    monkeypatch.setattr(scene, "scene_sha256", lambda task: hashed.append(task.name) or real(task))
    scene.clear_caches()
    try:
        task = get_task("open_door")
        actions = np.zeros((task.steps, 7))
        records = [action_record(task, actions, np.full(6, 0.01 * k)) for k in range(5)]
        replays = [scene.load_model(task) for _ in range(3)]  # each caller's own copy of the one compile
        assert scene._compiled.cache_info().misses == 1 and hashed == ["open_door"]
        assert len({id(m) for m in replays}) == 3
        assert {r.control_dt for r in records} == {scene.scene_facts(task).control_dt}
        assert {r.scene_sha256 for r in records} == {real(task)}
    finally:
        scene.clear_caches()


def test_clear_caches_drops_what_the_engine_compiled_of_every_task() -> None:
    """A process that changes a task's files calls it: nothing compiled before is handed out again."""
    from ros_difftransfer.engine import shape

    task = get_task("open_drawer_handle")
    scene.scene_facts(task)
    sigma = np.zeros(len(task.shape))
    sigma[0] = 0.05
    shape.shape_model(task, sigma)
    shape.shape_map(task)
    caches = (scene._compiled, scene.scene_facts, shape._compiled_at, shape.shape_map)
    assert all(c.cache_info().currsize for c in caches)
    scene.clear_caches()
    assert not any(c.cache_info().currsize for c in caches)
    scene.load_model(task)
    assert scene._compiled.cache_info().misses == 1  # compiled anew


def test_a_kitchen_scenes_hash_covers_the_fields_it_sets_not_the_defaults_it_keeps() -> None:
    import dataclasses

    from ros_difftransfer.engine.scene import kitchen_terms

    guarded, plain = get_task("kitchen_light_switch"), get_task("kitchen_knob")
    assert kitchen_terms(guarded.kitchen)["guard"] is True and "guard" not in kitchen_terms(plain.kitchen)
    assert {"joints", "contact", "timestep", "iterations"} <= set(kitchen_terms(plain.kitchen))
    unguarded = dataclasses.replace(guarded, kitchen=dataclasses.replace(guarded.kitchen, guard=False))
    assert scene_sha256(unguarded) != scene_sha256(guarded)  # a field set away from its default is covered
