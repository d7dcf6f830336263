"""The nodes' task_files parameter, and `transfer --via-ros` showing the Transfer action's feedback."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from ros_support import NEAR, SKIP_REASON, TASK, TEST_PLANNER

pytestmark = pytest.mark.ros
if SKIP_REASON:
    pytest.skip(SKIP_REASON, allow_module_level=True)

from ros_difftransfer import tasks  # noqa: E402


def _task_file(tmp_path: Path, **changes) -> Path:
    for f in tasks.ASSETS_DIR.glob("*.xml"):
        shutil.copy(f, tmp_path / f.name)
    doc = {**yaml.safe_load((tasks.ASSETS_DIR / "open_door.yaml").read_text()), "name": "node_door", **changes}
    path = tmp_path / "node_door.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_a_node_loads_the_task_files_of_its_parameter(registered_tasks, tmp_path: Path, monkeypatch) -> None:
    from ros_difftransfer.nodes.client import ros_node
    from ros_difftransfer.nodes.parameters import TASK_FILES_PARAMETER, declare, load_task_files

    path = _task_file(tmp_path)
    with ros_node("task_files_test", ros_args=["--ros-args", "-p", f"task_files:=['{path}']"]) as (node, _):
        default, text = TASK_FILES_PARAMETER["task_files"]
        declare(node, "task_files", default, text)
        assert load_task_files(node) == ["node_door"]
    assert tasks.get_task("node_door").task_file == path


def test_a_node_refuses_a_bad_task_file_with_one_line_naming_the_field(tmp_path: Path) -> None:
    path = _task_file(tmp_path, steps="many")
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "ros_difftransfer.nodes.transfer_node",
            "--ros-args",
            "-r",
            "__node:=task_files_refusal",
            "-p",
            f"task_files:=['{path}']",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 1
    fatal = [line for line in (out.stdout + out.stderr).splitlines() if "TaskFileError" in line]
    assert len(fatal) == 1 and "field 'steps'" in fatal[0] and str(path) in fatal[0], out.stdout + out.stderr


def test_transfer_via_ros_shows_the_actions_feedback_per_hop(ros_nodes, capsys) -> None:
    from ros_difftransfer import cli
    from ros_difftransfer.cli.transfer import _planner_budget

    assert _planner_budget() == TEST_PLANNER["budget"]
    code = cli.main(["transfer", "--task", TASK, "--delta", *map(str, NEAR), "--via-ros"])
    out = capsys.readouterr()
    assert code == 0, out.err
    hops = [line for line in out.err.splitlines() if line.startswith("hop ")]
    assert hops and all(f"/{TEST_PLANNER['budget']} of budget" in line for line in hops)
    assert "success    True" in out.out
