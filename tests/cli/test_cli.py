"""The command line: JSON output, result bags that verify replays, one-line refusals."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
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
    out = run_cli(
        "transfer",
        "--task",
        "open_door",
        "--delta",
        "0.02",
        "-0.02",
        "0",
        "0",
        "0",
        "0.1",
        "--method",
        "direct",
        "--json",
        "--out",
        str(tmp_path),
    )
    assert out.returncode == 0, out.stderr
    assert "hop " not in out.stderr  # --json is quiet: no progress
    result = json.loads(out.stdout)
    for key in (
        "task",
        "method",
        "delta_target",
        "success",
        "iterations",
        "distance",
        "distance_unit",
        "wall_s",
        "bag",
        "subtasks",
        "path",
    ):
        assert key in result
    assert result["success"] and result["method"] == "direct" and result["distance_unit"] == "deg"
    bag = Path(result["bag"])
    assert bag.parent == tmp_path and (bag / "metadata.yaml").exists()
    rec = read_actions(bag)
    assert rec.task == "open_door" and rec.delta[0] == pytest.approx(0.02) and rec.steps == get_task("open_door").steps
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


# --------------------------------------------------------------------------- progress, task files, render, plot

from ros_difftransfer import cli  # noqa: E402
from ros_difftransfer.engine.scene import scene_facts  # noqa: E402
from ros_difftransfer.tasks import get_task  # noqa: E402


def test_transfer_shows_a_line_per_hop_on_stderr_and_none_with_json(fake_run, capsys) -> None:
    assert cli.main(["transfer", "--task", "open_door"]) == 0
    out = capsys.readouterr()
    hops = [line for line in out.err.splitlines() if line.startswith("hop ")]
    assert len(hops) == 2 and "6/1500 of budget" in hops[1] and "task open_door" in out.out
    assert fake_run.calls[0][1] == list(get_task("open_door").hard_target)  # no --delta: the task's hard target
    assert cli.main(["transfer", "--task", "open_door", "--json"]) == 0
    out = capsys.readouterr()
    assert out.err == "" and json.loads(out.out)["task"] == "open_door"


def test_transfer_to_a_pose_asks_for_its_delta_and_refuses_a_bad_pose(fake_run, capsys) -> None:
    from ros_difftransfer.tasks.pose import task_pose_of_delta

    delta = [0.05, -0.05, 0.0, 0.0, 0.0, -0.3]
    position, orientation = task_pose_of_delta(
        get_task("open_door"), scene_facts(get_task("open_door")).base_pose0, delta
    )
    pose = [str(v) for v in [*position, *orientation]]
    assert cli.main(["transfer", "--task", "open_door", "--pose", *pose, "--json"]) == 0
    np.testing.assert_allclose(fake_run.calls[-1][1], delta, rtol=0, atol=1e-12)
    assert json.loads(capsys.readouterr().out)["target_pose"]["frame"] == "world"
    for args, words in (
        (["--pose", *pose, "--frame", "map"], "--frame: 'map' is not the frame"),
        (["--pose", *pose[:6], "2"], "--pose QX QY QZ QW: not a unit quaternion"),
        (["--frame", "world"], "--frame names the frame of --pose"),
    ):
        assert cli.main(["transfer", "--task", "open_door", *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err
    assert len(fake_run.calls) == 1
    assert cli.main(["transfer", "--task", "open_door", "--pose", *pose, "--delta", "0", "0", "0", "0", "0", "0"]) == 2
    assert "--delta: not allowed with argument --pose" in capsys.readouterr().err


def test_transfer_of_a_task_file_and_a_bad_one(registered_tasks, fake_run, tmp_path: Path, capsys, monkeypatch) -> None:
    import shutil

    import yaml

    from ros_difftransfer import tasks

    for f in tasks.ASSETS_DIR.glob("*.xml"):
        shutil.copy(f, tmp_path / f.name)
    doc = yaml.safe_load((tasks.ASSETS_DIR / "open_door.yaml").read_text())
    good = tmp_path / "my_door.yaml"
    good.write_text(yaml.safe_dump({**doc, "name": "my_door"}))
    assert cli.main(["transfer", "--task-file", str(good), "--json"]) == 0
    assert fake_run.calls[-1][0] == "my_door"
    capsys.readouterr()
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**doc, "name": "bad", "success_threshold": "five"}))
    assert cli.main(["transfer", "--task-file", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "field 'success_threshold'" in err[0]


def test_plot_bag_is_the_default_plot_and_other_kinds_are_siblings(tmp_path: Path) -> None:
    parser = cli.build_parser()
    assert cli.parse_args(["plot", "some_bag"], parser).plot_kind == "bag"
    assert cli.parse_args(["plot", "bag", "some_bag"], parser).bag == Path("some_bag")
    args = cli.parse_args(["plot", "landscape", "some_bag"], parser)
    assert args.plot_kind == "landscape" and args.bag == Path("some_bag")
    other = parser.plot_kinds.add_parser("histogram")
    other.add_argument("checkpoint")
    args = cli.parse_args(["plot", "histogram", "q.pt"], parser)
    assert args.plot_kind == "histogram" and args.checkpoint == "q.pt"


def test_render_and_plot_commands(tmp_path: Path, capsys, monkeypatch) -> None:
    from viz_support import short_result_bag

    bag = short_result_bag(tmp_path / "run")
    assert cli.main(["render", str(bag), "--out", str(tmp_path / "f.png"), "--width", "64", "--height", "48"]) == 0
    assert cli.main(["plot", str(bag), "--out", str(tmp_path / "p.png")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == [str(tmp_path / "f.png"), str(tmp_path / "p.png")]
    assert (tmp_path / "f.png").is_file() and (tmp_path / "p.png").is_file()
    monkeypatch.setenv("MUJOCO_GL", "wgl")
    assert cli.main(["render", str(bag), "--out", str(tmp_path / "g.gif")]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot render" in err[0] and not (tmp_path / "g.gif").exists()


def test_bag_play_passes_its_options_to_play_by_name(monkeypatch, capsys) -> None:
    from ros_difftransfer.nodes import player_node

    seen: dict = {}
    monkeypatch.setattr(player_node, "play", lambda bag, **kw: seen.update(bag=bag, **kw) or {"published": 0})
    argv = ["bag", "play", "b", "--rate", "2", "--loop", "--wait-subscribers", "1", "--remap", "/a:=/b", "--json"]
    assert cli.main(argv) == 0
    assert seen == {
        "bag": Path("b"),
        "rate": 2.0,
        "loop": True,
        "topics": None,
        "execute": False,
        "timeout": 120.0,
        "remap": ["/a:=/b"],
        "wait_for_subscribers": 1,
    }
    assert json.loads(capsys.readouterr().out) == {"published": 0}


def test_bag_reindex_rebuilds_a_truncated_bag_and_reports_what_it_did(tmp_path: Path) -> None:
    import numpy as np

    from ros_difftransfer.bags import JointStateFrame, write_demo_bag
    from ros_difftransfer.engine.demos import load_source
    from ros_difftransfer.tasks import get_task

    frames = [
        JointStateFrame(t=i * 1e-3, names=["a"] * 7, position=np.full(7, float(i)), velocity=np.zeros(7))
        for i in range(12000)
    ]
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


def test_tasks_lists_every_task_with_its_bounds_and_judge() -> None:
    from ros_difftransfer.tasks import TASK_NAMES, get_task

    out = run_cli("tasks", "--json")
    assert out.returncode == 0, out.stderr
    rows = {r["name"]: r for r in map(json.loads, out.stdout.splitlines())}
    assert list(rows) == list(TASK_NAMES)
    for name, row in rows.items():
        task = get_task(name)
        assert row["bounds"]["dyaw"] == [task.bounds_low[5], task.bounds_high[5]]
        assert (row["benchmark"] is not None) == (task.kitchen is not None) and row["description"] == task.description
    assert rows["kitchen_knob"]["benchmark"] == {"suite": "franka_kitchen", "element": "bottom burner"}
    assert rows["kitchen_knob"]["vary"] == ["dx", "dy", "dyaw"]
    assert rows["kitchen_knob"]["moves"] == "robot" and rows["close_grill"]["moves"] == "object"
    text = run_cli("tasks")
    assert text.returncode == 0 and "judged also by franka_kitchen's 'microwave'" in text.stdout


# --------------------------------------------------------------------------- verify --perturb


def test_verify_perturb_prints_the_success_rate_and_exits_by_the_nominal_and_min_rate(capsys) -> None:
    from ros_difftransfer.engine.perturb import SAMPLES
    from ros_difftransfer.tasks.paths import BAGS_DIR

    bag = str(BAGS_DIR / "close_grill_source")
    assert cli.parse_args(["verify", bag, "--perturb"]).perturb == SAMPLES  # a bare --perturb: the default N
    code = cli.main(["verify", bag, "--perturb", "3", "--seed", "1", "--min-rate", "1", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert out["samples"] == 3 and out["seed"] == 1 and len(out["rows"]) == 3 and 0.0 <= out["success_rate"] <= 1.0
    assert out["passed"] == (out["nominal_success"] and out["success_rate"] == 1.0)
    assert code == (0 if out["passed"] else 1)
    plain = cli.main(["verify", bag, "--json"])
    nominal = json.loads(capsys.readouterr().out)
    assert out["rows"][0]["distance"] == nominal["distance"] == out["nominal_distance"]
    assert cli.main(["verify", bag, "--perturb", "3", "--seed", "1", "--min-rate", "0"]) == plain
    text = capsys.readouterr().out
    assert f"success rate {round(out['success_rate'] * 3)}/3" in text and "median" in text


@pytest.mark.parametrize(
    "args, words",
    [
        (["--perturb", "0"], "N >= 1"),
        (["--seed", "1"], "add --perturb"),
        (["--perturb", "2", "--min-rate", "1.5"], "--min-rate must be within [0, 1]"),
        (["--perturb", "2", "--seed", "-1"], "seed must be a whole number >= 0"),
    ],
)
def test_verify_perturb_refuses_what_is_no_sweep_in_one_line(args: list[str], words: str, capsys) -> None:
    from ros_difftransfer.tasks.paths import BAGS_DIR

    assert cli.main(["verify", str(BAGS_DIR / "close_grill_source"), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err


def test_maml_train_meta_trains_the_task_through_its_simulator(tmp_path: Path, monkeypatch, capsys) -> None:
    """`maml-train` hands meta_train the task, its source and a solver port over the task's own
    simulator (the training itself, minutes of it, is tests/methods/test_maml.py's)."""
    from types import SimpleNamespace

    import ros_difftransfer.methods.maml.train as train
    from ros_difftransfer.sim.simulator import get_simulator

    seen = {}

    def fake(task, source, port, config, **kwargs):
        seen.update(task=task, port=port, save_to=kwargs["save_to"])
        return SimpleNamespace(epochs=1, wall_s=1.0, stopped="", meta_loss=[0.5])

    monkeypatch.setattr(train, "meta_train", fake)
    out = tmp_path / "close_grill.pt"
    assert cli.main(["maml-train", "--task", "close_grill", "--epochs", "1", "--out", str(out)]) == 0
    assert seen["task"] is get_task("close_grill") and seen["port"].sim is get_simulator(get_task("close_grill"))
    assert Path(seen["save_to"]) == out and "1 epochs" in capsys.readouterr().out
