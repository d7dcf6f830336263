"""transfer-many's target files for a shape task: 6 + k numbers a row, or columns named in a first row."""

from pathlib import Path

import numpy as np
import pytest

from ros_difftransfer.tasks import get_task
from ros_difftransfer.transfer.targets import read_targets


def test_a_header_names_the_columns_and_the_others_are_zero(tmp_path: Path) -> None:
    task = get_task("open_drawer_handle")
    names = task.shape_names
    path = tmp_path / "shapes.csv"
    path.write_text(f"# shape-only targets\n{names[0]}, dx\n0.05, 0.01\n0.9, 0\n0.01\n")
    rows = read_targets(path, task)
    assert rows.lines == [3] and len(rows.problems) == 2
    want = np.zeros(task.dim)
    want[6], want[0] = 0.05, 0.01
    np.testing.assert_allclose(rows.targets[0], want)
    assert f"{names[0]}=0.9 not in" in rows.problems[0]  # out of bounds, named by the parameter
    assert "must have 2 values" in rows.problems[1]


def test_rows_without_a_header_are_the_task_point_or_delta_alone(tmp_path: Path) -> None:
    task = get_task("open_drawer_handle")
    full = [0, 0, 0, 0, 0, 0] + [p.high for p in task.shape]
    path = tmp_path / "points.txt"
    path.write_text(f"{' '.join(map(str, full))}\n0.01 0 0 0 0 0\n0 0 0 0 0 0 0.01\nnot a row\n")
    rows = read_targets(path, task)
    assert rows.lines == [1, 2]
    np.testing.assert_allclose(rows.targets[0], full)
    np.testing.assert_allclose(rows.targets[1][6:], 0.0)  # Δs alone: the source shape
    assert ":3:" in rows.problems[0] and f"not 6 or {task.dim} numbers" in rows.problems[1]


def test_a_header_naming_an_unknown_or_repeated_column_is_refused(tmp_path: Path) -> None:
    task = get_task("open_drawer_handle")
    path = tmp_path / "bad.csv"
    path.write_text(f"dx {task.shape_names[0]} handle_colour\n0 0 0\n")
    with pytest.raises(ValueError, match="column 'handle_colour' is not one of task open_drawer_handle's"):
        read_targets(path, task)
    path.write_text("dx dx\n0 0\n")
    with pytest.raises(ValueError, match="column 'dx' is named twice"):
        read_targets(path, task)
