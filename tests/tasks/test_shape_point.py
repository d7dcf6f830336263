"""`shape_point`: a target shape σ from parallel names and values, the one parse behind the
command line's `--shape` and a request's shape fields; each refusal says what is wrong and where."""

import numpy as np
import pytest

from ros_difftransfer.tasks import ShapeError, get_task, shape_point

TASK = "open_drawer_handle"  # standoff [-0.03, 0.25], length [-0.08, 0.1], height [-0.05, 0.05] m


def test_named_parameters_take_their_values_in_the_tasks_order_and_the_others_stay_at_zero() -> None:
    task = get_task(TASK)
    sigma = shape_point(task, ["height", "standoff"], [0.05, -0.03])
    assert sigma.dtype == np.float64 and sigma.tolist() == [-0.03, 0.0, 0.05]
    assert shape_point(task, [], []).tolist() == [0.0, 0.0, 0.0]  # the source shape
    assert shape_point(get_task("close_grill"), [], np.array([])).shape == (0,)  # no parameters, none asked


@pytest.mark.parametrize(
    "task_name, names, values, where, index, message",
    [
        ("close_grill", ["standoff"], [0.01], "task", None, "task close_grill has no shape parameters"),
        (TASK, ["standoff"], [0.01, 0.02], "count", None, "2 values for the 1 names"),
        (TASK, ["knob"], [0.01], "name", 0, "task open_drawer_handle has no shape parameter 'knob' (its parameters: "),
        (TASK, ["length", "length"], [0.01, 0.02], "name", 1, "length is given twice"),
        (TASK, ["length", "standoff"], [0.0, 0.3], "value", 1, "standoff=0.3 not in [-0.03, 0.25] m"),
        (TASK, ["height"], [float("nan")], "value", 0, "height=nan not in [-0.05, 0.05] m"),
        (TASK, ["height"], [float("-inf")], "value", 0, "height=-inf not in"),
    ],
)
def test_a_bad_shape_is_refused_saying_what_and_where(task_name, names, values, where, index, message) -> None:
    with pytest.raises(ShapeError) as err:
        shape_point(get_task(task_name), names, values)
    assert str(err.value).startswith(message), str(err.value)
    assert (err.value.where, err.value.index) == (where, index)
    assert isinstance(err.value, ValueError)


def test_a_long_unknown_name_is_echoed_cut_short() -> None:
    with pytest.raises(ShapeError, match=r"\.\.\. \(100002 characters\)") as err:
        shape_point(get_task(TASK), ["x" * 100_000], [0.0])
    assert len(str(err.value)) < 400


def test_the_bounds_hold_their_ends() -> None:
    task = get_task(TASK)
    assert shape_point(task, ["standoff", "length"], [0.25, -0.08]).tolist() == [0.25, -0.08, 0.0]
