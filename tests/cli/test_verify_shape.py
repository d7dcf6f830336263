"""`difftransfer verify` of a shape task's bag replays on the bag's target shape (the exact model)."""

import json
from pathlib import Path

import numpy as np
import pytest

from ros_difftransfer import cli
from ros_difftransfer.bags import write_result_bag
from ros_difftransfer.engine.demos import action_record, load_source
from ros_difftransfer.tasks import get_task

TASK = "open_drawer_handle"


def _bag(path: Path, point: np.ndarray) -> Path:
    """A bag whose actions are the source demonstration's, recorded for the task point `point`."""
    task = get_task(TASK)
    source = load_source(task)
    return write_result_bag(path, actions=action_record(task, source.actuator_targets, point), method="direct")


@pytest.mark.parametrize("perturb", [False, True])
def test_verify_replays_on_the_target_shape(tmp_path: Path, capsys, perturb: bool) -> None:
    task = get_task(TASK)
    far = np.zeros(task.dim)
    far[6] = 0.08  # the bar 8 cm farther out: the demonstration pulls it 7 cm short
    extra = ["--perturb", "4"] if perturb else []
    codes, outs = [], []
    for name, point in (("source", np.zeros(task.dim)), ("far", far)):
        codes.append(cli.main(["verify", str(_bag(tmp_path / name, point)), "--json", *extra]))
        outs.append(json.loads(capsys.readouterr().out))
    assert codes == [0, 1]  # the same actions: on the source shape they pass, on the far one not
    assert outs[1]["shape"][task.shape_names[0]] == pytest.approx(0.08)
    if not perturb:
        assert outs[0]["success"] and not outs[1]["success"] and outs[1]["distance"] > task.success_threshold
