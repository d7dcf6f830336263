"""A request's shape fields parsed (issue #40): σ from parallel names and values, each refusal
naming its field; TransferMany's shapes per target; batched sim deltas of 6 + k. No DDS traffic."""

from __future__ import annotations

import numpy as np
import pytest
from ros_support import SKIP_REASON

pytestmark = pytest.mark.ros
if SKIP_REASON:
    pytest.skip(SKIP_REASON, allow_module_level=True)

from ros_difftransfer.nodes import convert  # noqa: E402
from ros_difftransfer.nodes.messages import f64  # noqa: E402
from ros_difftransfer.nodes.planner_jobs import many_shapes  # noqa: E402
from ros_difftransfer.tasks import get_task  # noqa: E402

TASK = "open_drawer_handle"


def test_named_parameters_set_their_values_and_the_others_stay_at_the_source() -> None:
    task = get_task(TASK)
    last = task.shape_names[-1]
    sigma = convert.check_shape(task, [last], f64([task.shape[-1].high]))
    assert sigma.tolist() == [0.0] * (len(task.shape) - 1) + [task.shape[-1].high]
    assert convert.check_shape(task, [], f64([])).tolist() == [0.0] * len(task.shape)
    point = convert.with_shape(task, np.zeros(task.dim), sigma)
    assert point.shape == (task.dim,) and point[-1] == task.shape[-1].high


@pytest.mark.parametrize(
    "task_name, names, values, message",
    [
        ("close_grill", ["standoff"], [0.01], "shape_names: task close_grill has no shape parameters"),
        (TASK, ["standoff", "standoff"], [0.01, 0.02], "shape_names[1]: standoff is given twice"),
        (TASK, ["knob"], [0.01], "shape_names[0]: task open_drawer_handle has no shape parameter 'knob'"),
        (TASK, ["standoff"], [0.01, 0.02], "shape_values: 2 values for the 1 names of shape_names"),
        (TASK, ["standoff"], [-1.0], "shape_values[0]: standoff=-1 not in"),
        (TASK, ["standoff"], [float("inf")], "shape_values[0]: standoff=inf not in"),
    ],
)
def test_a_bad_shape_is_refused_naming_its_field(task_name, names, values, message) -> None:
    with pytest.raises(ValueError) as err:
        convert.check_shape(get_task(task_name), names, f64(values))
    assert str(err.value).startswith(message), str(err.value)


def test_a_whole_task_point_and_shape_fields_together_are_refused() -> None:
    task = get_task(TASK)
    point = np.zeros(task.dim)
    point[6] = 0.01
    with pytest.raises(ValueError, match="delta_target and shape_names: give the shape one way, not both"):
        convert.with_shape(task, point, point[6:])


def test_transfer_many_shapes_are_one_row_per_target() -> None:
    task = get_task(TASK)
    targets = [np.zeros(task.dim), np.zeros(task.dim)]
    got = many_shapes(task, targets, ["standoff"], np.array([0.01, 0.02]))
    assert [t[6] for t in got] == [0.01, 0.02] and all(t.shape == (task.dim,) for t in got)
    with pytest.raises(ValueError, match=r"shapes: expected 2 targets x 1 shape_names = 2 values, got 3"):
        many_shapes(task, targets, ["standoff"], np.array([0.01, 0.02, 0.03]))
    with pytest.raises(ValueError, match=r"shapes\[1\]: standoff=9 not in"):
        many_shapes(task, targets, ["standoff"], np.array([0.01, 9.0]))  # the field's index 1


def test_batched_sim_deltas_are_task_points() -> None:
    task = get_task(TASK)
    flat = np.zeros(2 * task.dim)
    flat[6] = 0.01
    rows = convert.deltas_from(f64(flat), task, 2)
    assert rows.shape == (2, task.dim) and rows[0, 6] == 0.01
    with pytest.raises(ValueError, match=f"expected 2 x {task.dim}"):
        convert.deltas_from(f64(np.zeros(12)), task, 2)
