"""A task's scene facts: what the C engine's model says, computed once per task and process."""

from __future__ import annotations

import numpy as np
import pytest

from ros_difftransfer import scene
from ros_difftransfer.tasks import TASK_NAMES, get_task, scene_sha256


@pytest.mark.parametrize("name", TASK_NAMES)
def test_scene_facts_are_the_models(name: str) -> None:
    task = get_task(name)
    m = scene.load_model(task)
    facts = scene.scene_facts(name)
    assert facts.control_dt == m.opt.timestep * task.substeps and facts.sha256 == scene_sha256(task)
    np.testing.assert_array_equal(facts.ctrl_low, m.actuator_ctrlrange[:, 0])
    np.testing.assert_array_equal(facts.ctrl_high, m.actuator_ctrlrange[:, 1])


def test_labelling_actions_parses_and_hashes_the_scene_once(monkeypatch: pytest.MonkeyPatch) -> None:
    from ros_difftransfer.demos import action_record

    calls = {"load_model": 0, "scene_sha256": 0}

    def counted(name, fn):
        def wrapper(*args, **kwargs):
            calls[name] += 1
            return fn(*args, **kwargs)
        return wrapper

    monkeypatch.setattr(scene, "load_model", counted("load_model", scene.load_model))
    monkeypatch.setattr(scene, "scene_sha256", counted("scene_sha256", scene.scene_sha256))
    scene.scene_facts.cache_clear()
    try:
        task = get_task("open_door")
        actions = np.zeros((task.steps, 7))
        records = [action_record(task, actions, np.full(6, 0.01 * k)) for k in range(5)]
        assert calls == {"load_model": 1, "scene_sha256": 1}
        assert {r.control_dt for r in records} == {scene.scene_facts("open_door").control_dt}
        assert {r.scene_sha256 for r in records} == {scene_sha256(task)}
    finally:
        scene.scene_facts.cache_clear()
