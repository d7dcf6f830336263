"""The command line: JSON output, result bags that verify replays, one-line refusals."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ros_difftransfer.bags import bag_info, read_actions, read_summary

CLI = [sys.executable, "-m", "ros_difftransfer.cli"]


def run_cli(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout, env=os.environ.copy())


@pytest.mark.parametrize(
    "args, words",
    [
        (["--task", "close_gril", "--delta", "0", "0", "0", "0", "0", "0"], "invalid choice"),
        (["--task", "close_grill", "--delta", "0", "0", "0", "0", "0"], "expected 6 arguments"),
        (["--task", "close_grill", "--delta", "0", "0", "0", "0", "0", "nan"], "finite"),
        (["--task", "open_drawer", "--delta", "0.5", "0", "0", "0", "0", "0"], "outside the bounds"),
        (["--task", "close_grill", "--delta", "0", "0", "0", "0", "0", "x"], "invalid float"),
    ],
)
def test_bad_input_exits_nonzero_with_one_clear_line(args: list[str], words: str) -> None:
    out = run_cli("transfer", *args, timeout=120)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], out.stderr
    assert out.stdout == ""


def test_direct_transfer_json_bag_and_verify(tmp_path: Path) -> None:
    out = run_cli("transfer", "--task", "open_door", "--delta", "0.02", "-0.02", "0", "0", "0", "0.1",
                  "--method", "direct", "--json", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    for key in ("task", "method", "delta_target", "success", "iterations", "distance", "distance_unit", "wall_s",
                "bag", "subtasks", "path"):
        assert key in result
    assert result["success"] and result["method"] == "direct" and result["distance_unit"] == "deg"
    bag = Path(result["bag"])
    assert bag.parent == tmp_path and (bag / "metadata.yaml").exists()
    rec = read_actions(bag)
    assert rec.task == "open_door" and rec.delta[0] == pytest.approx(0.02) and rec.steps == 150
    summary = read_summary(bag)
    assert summary is not None and summary.iterations == result["iterations"]
    topics = {t["name"] for t in bag_info(bag)["topics"]}
    assert {"/difftransfer/actions", "/difftransfer/source_actions", "/joint_states"} <= topics

    ver = run_cli("verify", str(bag), "--json", timeout=120)
    assert ver.returncode == 0, ver.stderr
    v = json.loads(ver.stdout)
    assert v["success"] and v["scene_matches"]
    assert v["distance"] == pytest.approx(result["distance"], abs=1e-9)


def test_verify_refuses_a_missing_bag(tmp_path: Path) -> None:
    out = run_cli("verify", str(tmp_path / "nope"), timeout=120)
    assert out.returncode != 0
    assert len(out.stderr.strip().splitlines()) == 1


def test_bag_reindex_rebuilds_a_truncated_bag_and_reports_what_it_did(tmp_path: Path) -> None:
    import numpy as np

    from ros_difftransfer.bags import JointStateFrame, write_demo_bag
    from ros_difftransfer.demos import load_source
    from ros_difftransfer.tasks import get_task

    frames = [JointStateFrame(t=i * 1e-3, names=["a"] * 7, position=np.full(7, float(i)), velocity=np.zeros(7))
              for i in range(12000)]
    bag = write_demo_bag(tmp_path / "cut", load_source(get_task("close_grill")), frames)
    mcap = bag / "cut_0.mcap"
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    out = run_cli("bag", "reindex", str(bag), "--json", timeout=120)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["changed"] and 0 < result["counts"]["/joint_states"] < 12000 and result["dropped_bytes"] > 0
    assert bag_info(bag)["complete"]
    again = run_cli("bag", "reindex", str(bag), timeout=120)
    assert again.returncode == 0 and "already whole" in again.stdout
    missing = run_cli("bag", "reindex", str(tmp_path / "nope"), timeout=120)
    assert missing.returncode == 2 and "no such bag" in missing.stderr
