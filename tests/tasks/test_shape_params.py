"""Shape parameters in a task file: parsed into `Task.shape`, every field checked, and the task
point (Δs, then σ) validated and drawn over their bounds."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from ros_difftransfer.tasks import (
    ASSETS_DIR,
    PAPER_TASKS,
    SHAPE_TASKS,
    TaskFileError,
    get_task,
    parse_task,
    random_targets,
    validate_delta,
)


def test_the_drawer_handle_task_has_its_three_shape_parameters() -> None:
    task = get_task("open_drawer_handle")
    assert task.shape_names == ("standoff", "length", "height") and task.dim == 9
    standoff, height = task.shape[0], task.shape[2]
    assert (standoff.unit, standoff.low, standoff.high) == ("m", -0.03, 0.25)
    effects = {(e.kind, e.name, e.field): e.coefficients for e in standoff.effects}
    assert effects[("geom", "drawer_middle_handle", "pos")] == (-1.0, 0.0, 0.0)
    assert effects[("geom", "handle_post_left", "size")] == (0.5, 0.0, 0.0)
    assert {e.coefficients for e in height.effects} == {(0.0, 0.0, 1.0)}  # the bar and its posts move up
    low, high = task.bounds
    assert low.shape == high.shape == (9,) and (low[6], high[7], high[8]) == (-0.03, 0.1, 0.05)
    assert len(task.hard_target) == 9 and task.hard_target[6:] == (0.08, 0.0, 0.04)


@pytest.mark.parametrize("name", PAPER_TASKS)
def test_a_pose_task_has_no_shape_and_six_numbers_a_point(name: str) -> None:
    task = get_task(name)
    assert task.shape == () and task.dim == 6 and task.bounds[0].shape == (6,)


def test_a_task_point_is_delta_then_shape_and_delta_alone_is_the_source_shape() -> None:
    task = get_task("open_drawer_handle")
    assert validate_delta(task, [0.1, 0, 0, 0, 0, 0]).tolist() == [0.1, 0, 0, 0, 0, 0, 0, 0, 0]
    assert validate_delta(task, [0, 0, 0, 0, 0, 0, 0.05, -0.02, 0.01])[6:].tolist() == [0.05, -0.02, 0.01]
    with pytest.raises(ValueError, match=r"standoff=0\.3 not in \[-0\.03, 0\.25\]"):
        validate_delta(task, [0, 0, 0, 0, 0, 0, 0.3, 0, 0])
    with pytest.raises(ValueError, match="6 values .* \\+ 3 shape values \\(standoff length height\\), got 7"):
        validate_delta(task, [0, 0, 0, 0, 0, 0, 0.05])


@pytest.mark.parametrize("name", SHAPE_TASKS)
def test_random_targets_of_a_shape_task_vary_its_shape_within_the_bounds(name: str) -> None:
    """And Δs only in the task's `vary` dimensions: none for a shape alone, x, y and yaw where
    shape and pose change together."""
    task = get_task(name)
    targets = random_targets(task, 50, seed=3)
    low, high = task.bounds
    fixed = [k for k in range(6) if k not in task.vary]
    assert targets.shape == (50, task.dim) and np.all(targets[:, fixed] == 0)
    assert all(np.ptp(targets[:, k]) > 0.5 * (high[k] - low[k]) for k in task.vary)
    assert np.all((targets >= low) & (targets <= high))
    assert np.ptp(targets[:, 6:], axis=0).min() > 0.5 * (high[6:] - low[6:]).min()
    assert np.array_equal(targets, random_targets(task, 50, seed=3))


def _doc(**shape_changes) -> dict:
    doc = yaml.safe_load((ASSETS_DIR / "open_drawer_handle.yaml").read_text())
    doc["shape"]["standoff"].update(shape_changes)
    return doc


@pytest.mark.parametrize(
    "changes, words",
    [
        ({"unit": "cm"}, r"field 'shape.standoff.unit': must be m"),
        ({"bounds": [0.01, 0.1]}, r"field 'shape.standoff.bounds': must be \[low, high\] with low <= 0 <= high"),
        ({"bounds": [0.0]}, r"field 'shape.standoff.bounds': must be a list of 2 numbers"),
        ({"hard_target": 0.5}, r"field 'shape.standoff.hard_target': 0.5 is not in the bounds"),
        ({"effects": []}, r"field 'shape.standoff.effects': must be a non-empty list"),
        ({"effects": [{"geom": "a", "body": "b", "pos": [1, 0, 0]}]}, r"effects\[0\]': must name exactly one geom"),
        ({"effects": [{"body": "drawer_middle", "size": [1, 0, 0]}]}, r"effects\[0\].size': a body has no size"),
        ({"effects": [{"geom": "drawer_middle_handle"}]}, r"effects\[0\]': must change size or pos"),
        ({"effects": [{"geom": "drawer_middle_handle", "pos": [1, 0]}]}, r"effects\[0\].pos': must be a list of 3"),
        ({"effects": [{"geom": "x", "radius": 1}]}, r"effects\[0\].radius': unknown field"),
        ({"effects": [{"body": "object_base", "pos": [1, 0, 0]}]}, r"is the base that Δs moves"),
        ({"colour": "red"}, r"field 'shape.standoff.colour': unknown field"),
    ],
)
def test_a_bad_shape_parameter_is_refused_naming_its_field(changes: dict, words: str) -> None:
    with pytest.raises(TaskFileError, match=words):
        parse_task(_doc(**changes), Path("my_task.yaml"), None)


def test_a_shape_parameter_named_as_delta_is_refused_and_a_kitchen_scene_may_have_one() -> None:
    doc = _doc()
    doc["shape"]["dx"] = doc["shape"].pop("standoff")
    with pytest.raises(TaskFileError, match=r"field 'shape.dx': .*not a Δs name"):
        parse_task(doc, Path("t.yaml"), None)
    kitchen = yaml.safe_load((ASSETS_DIR / "kitchen_knob.yaml").read_text())
    kitchen["shape"] = _doc()["shape"]
    assert parse_task(kitchen, Path("k.yaml"), None).shape_names == ("standoff", "length", "height")


def test_an_empty_vary_is_for_shape_tasks_only() -> None:
    doc = yaml.safe_load((ASSETS_DIR / "open_drawer.yaml").read_text())
    doc["vary"] = []
    with pytest.raises(TaskFileError, match="field 'vary': .*empty only with shape"):
        parse_task(doc, Path("t.yaml"), None)
