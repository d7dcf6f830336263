"""`difftransfer transfer --shape NAME=VALUE ...`: a shape task's target shape, with or without
--delta; a malformed pair, an unknown name or an out-of-bounds value refused naming it."""

import json

import pytest

from ros_difftransfer import cli
from ros_difftransfer.tasks import get_task


def test_shape_alone_is_at_delta_zero_and_with_delta_both(fake_run, capsys) -> None:
    assert cli.main(["transfer", "--task", "open_drawer_handle", "--shape", "standoff=0.05", "--json"]) == 0
    assert fake_run.calls[-1][1] == [0, 0, 0, 0, 0, 0, 0.05, 0, 0]
    assert json.loads(capsys.readouterr().out)["shape"] == {"standoff": 0.05, "length": 0.0, "height": 0.0}
    args = ["--delta", "0.05", "0", "0", "0", "0", "0.1", "--shape", "length=-0.02", "standoff=0.01"]
    assert cli.main(["transfer", "--task", "open_drawer_handle", *args]) == 0
    assert fake_run.calls[-1][1] == [0.05, 0, 0, 0, 0, 0.1, 0.01, -0.02, 0]
    assert "standoff +0.010 m" in capsys.readouterr().out
    assert cli.main(["transfer", "--task", "open_door_width", "--json"]) == 0  # no target: the hard one
    assert fake_run.calls[-1][1] == list(get_task("open_door_width").hard_target)


@pytest.mark.parametrize(
    "task, pairs, words",
    [
        ("open_drawer_handle", ["handle=0.05"], "'handle' (its parameters: standoff, length, height)"),
        ("open_drawer_handle", ["standoff=0.5"], "standoff=0.5 not in [-0.03, 0.25]"),
        ("open_drawer_handle", ["standoff"], "'standoff' is not NAME=VALUE"),
        ("open_drawer_handle", ["standoff=far"], "standoff='far' is not a number"),
        ("open_drawer_handle", ["length=0.01", "length=0.02"], "length is given twice"),
        ("open_drawer", ["standoff=0.05"], "task open_drawer has no shape parameters"),
    ],
)
def test_a_bad_shape_is_refused_in_one_line_naming_it(fake_run, capsys, task: str, pairs: list, words: str) -> None:
    assert cli.main(["transfer", "--task", task, "--shape", *pairs]) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1 and not fake_run.calls


def test_tasks_json_lists_the_shape_parameters(capsys) -> None:
    assert cli.main(["tasks", "--json"]) == 0
    rows = {r["name"]: r for r in map(json.loads, capsys.readouterr().out.splitlines())}
    assert rows["open_drawer"]["shape"] == {}
    width = rows["open_door_width"]["shape"]["width"]
    assert width["bounds"] == [-0.35, 0.3] and width["unit"] == "m"
    assert {"geom": "door_handle", "pos": [0, -1, 0]} in width["effects"]
