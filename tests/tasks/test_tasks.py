import math

import numpy as np
import pytest

from ros_difftransfer.engine.scene import scene_sha256
from ros_difftransfer.tasks import (
    DEG,
    KITCHEN_SHAPE_TASKS,
    KITCHEN_TASKS,
    PAPER_TASKS,
    SHAPE_TASKS,
    TASK_NAMES,
    get_task,
    validate_delta,
)


def test_the_paper_tasks_and_the_kitchen_tasks_are_registered() -> None:
    assert set(PAPER_TASKS) == {"close_grill", "change_clock", "open_door", "open_drawer"}
    assert set(KITCHEN_TASKS) == {"kitchen_microwave", "kitchen_slide_cabinet", "kitchen_light_switch", "kitchen_knob"}
    assert KITCHEN_SHAPE_TASKS == ("kitchen_microwave_handle",)
    assert TASK_NAMES == PAPER_TASKS + KITCHEN_TASKS + SHAPE_TASKS + KITCHEN_SHAPE_TASKS


@pytest.mark.parametrize("name", PAPER_TASKS)
def test_bounds_cover_the_issue_ranges(name: str) -> None:
    task = get_task(name)
    low, high = task.bounds
    assert low[0] <= -0.15 and high[0] >= 0.15 and low[1] <= -0.15 and high[1] >= 0.15
    yaw = {"close_grill": (-90, 90), "change_clock": (0, 72), "open_door": (-45, 45), "open_drawer": (-45, 45)}[name]
    assert math.isclose(low[5], yaw[0] * DEG) and math.isclose(high[5], yaw[1] * DEG)
    assert validate_delta(task, task.hard_target).shape == (6,)


@pytest.mark.parametrize("name", PAPER_TASKS)
def test_success_thresholds_no_looser_than_the_issue(name: str) -> None:
    task = get_task(name)
    assert task.success_threshold <= (0.02 if task.unit == "m" else 5.0)
    assert task.succeeded(task.from_unit(task.goal))
    assert not task.succeeded(task.from_unit(task.goal + 2 * task.success_threshold))


@pytest.mark.parametrize(
    "delta, words",
    [
        ([0, 0, 0, 0, 0], "6 values"),
        ([0, 0, 0, 0, 0, float("nan")], "finite"),
        ([0.5, 0, 0, 0, 0, 0], "outside the bounds"),
        (["a", 0, 0, 0, 0, 0], "6 numbers"),
    ],
)
def test_validate_delta_refuses_bad_input(delta: list, words: str) -> None:
    with pytest.raises(ValueError, match=words):
        validate_delta(get_task("close_grill"), delta)


def test_unknown_task_names_the_known_ones() -> None:
    with pytest.raises(ValueError, match="close_grill"):
        get_task("close_gril")


def test_scene_hash_covers_included_robot(tmp_path, monkeypatch) -> None:
    import shutil

    import ros_difftransfer.tasks.types as spec

    for f in spec.ASSETS_DIR.glob("*.xml"):
        shutil.copy(f, tmp_path / f.name)
    task = get_task("close_grill")
    before = scene_sha256(task)
    monkeypatch.setattr(spec, "ASSETS_DIR", tmp_path)
    assert scene_sha256(task) == before
    (tmp_path / "panda_arm.xml").write_text((tmp_path / "panda_arm.xml").read_text() + "\n")
    assert scene_sha256(task) != before
    assert np.all(np.isfinite(task.bounds[0]))
