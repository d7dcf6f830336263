"""`difftransfer demos import`: a demonstration from a JointState bag that another program wrote.

The bags here are written by rosbags' own writer (not the project's), with the Franka FR3's joint
names and a rate 2.5 times the task's control rate, from the C replay of the task's built-in
demonstration: what a robot recording the same skill would have published on /joint_states.
`write_joint_state_bag` and `foreign_recording` are also used by tests/nodes/test_imported_demo.py.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from ros_difftransfer import cli
from ros_difftransfer.engine import demo_import, demos
from ros_difftransfer.engine.controller import executed
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.engine.scene import scene_facts
from ros_difftransfer.tasks import get_task

TASK = "open_door"
#: The FR3's names for the Panda's seven arm joints, and the map back.
FR3 = [f"fr3_joint{i}" for i in range(1, 8)]
JOINT_MAP = ",".join(f"fr3_joint{i}:panda_joint{i}" for i in range(1, 8))
#: The recording's rate over the task's control rate.
RATE = 2.5
START_NS = 1_766_000_000_000_000_000


def write_joint_state_bag(
    path: Path,
    times: np.ndarray,
    names: list[str],
    positions: np.ndarray,
    storage: str = "mcap",
    topic: str = "/joint_states",
) -> Path:
    """A rosbag2 bag of sensor_msgs/JointState written by rosbags' Writer: one message per time
    (s, log time and header stamp), positions (n, len(names)), no velocity or effort."""
    store = get_typestore(Stores.ROS2_JAZZY)
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        conn = writer.add_connection(topic, JointState.__msgtype__, typestore=store)
        for t, q in zip(times, positions, strict=True):
            ns = START_NS + int(round(t * 1e9))
            msg = JointState(
                header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""),
                name=list(names),
                position=np.asarray(q, float),
                velocity=np.zeros(0),
                effort=np.zeros(0),
            )
            writer.write(conn, ns, store.serialize_cdr(msg, JointState.__msgtype__))
    return path


def foreign_recording(
    task_name: str, rate: float = RATE, lead_s: float = 0.0, tail_s: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The robot's joints during the C replay of the task's own demonstration, sampled at `rate`
    times the control rate: (times, positions (n, 7 + 1 finger joint the task lacks), the replay's
    postures (T, 7)). Home for `lead_s` before the motion, the last posture for `tail_s` after."""
    task = get_task(task_name)
    dt = scene_facts(get_task(task_name)).control_dt
    rep = replay(task, demos.load_source(task).actuator_targets, np.zeros(6))
    knots = np.arange(task.steps + 1) * dt
    path = np.vstack([task.home, rep.robot_qpos])
    n = int(round((lead_s + task.steps * dt + tail_s) * rate / dt))
    times = np.arange(n + 1) * dt / rate
    arm = np.stack([np.interp(times - lead_s, knots, path[:, j]) for j in range(path.shape[1])], axis=1)
    finger = np.full((len(times), 1), 0.04)
    return times, np.hstack([arm, finger]), rep.robot_qpos


def _bag(tmp_path: Path, name: str = "recorded", storage: str = "mcap", **kw) -> Path:
    times, positions, _ = foreign_recording(TASK, **kw)
    return write_joint_state_bag(tmp_path / name, times, FR3 + ["fr3_finger_joint1"], positions, storage)


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_foreign_bag_at_another_rate_imports_with_a_joint_map(tmp_path: Path, storage: str, capsys) -> None:
    task = get_task(TASK)
    times, positions, recorded = foreign_recording(TASK)
    bag = write_joint_state_bag(tmp_path / "recorded", times, FR3 + ["fr3_finger_joint1"], positions, storage)
    out = tmp_path / "demos"
    code = cli.main(["demos", "import", str(bag), "--task", TASK, "--joint-map", JOINT_MAP, "--out", str(out)])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    line = _one_line(printed.out)
    assert "250 Hz" in line and "success True" in line and line.endswith(str(out / f"{TASK}_source")), line
    record = demos.load_source(task, out / f"{TASK}_source")  # what --source and source_bag take
    assert record.joint_names == task.joint_names and record.actuator_targets.shape == (task.steps, 7)
    # Step k's action is the posture recorded at (k+1) control steps, as the robot's controller runs
    # it (the limit filter): the replay's, to resampling error (which the filter carries on where
    # the contacts jolt the arm).
    np.testing.assert_allclose(record.actuator_targets, executed(task, recorded), atol=1e-2)
    # ... which is the original's targets but for the servo's lag.
    np.testing.assert_allclose(record.actuator_targets, demos.load_source(task).actuator_targets, atol=0.1)
    rep = replay(task, record.actuator_targets, np.zeros(6))
    assert rep.success and rep.distance < task.success_threshold


def test_a_recording_longer_than_the_horizon_is_refused_and_cut_by_start_and_end(tmp_path: Path, capsys) -> None:
    horizon = get_task(TASK).steps * scene_facts(get_task(TASK)).control_dt
    bag = _bag(tmp_path, lead_s=1.0, tail_s=0.5)
    args = ["demos", "import", str(bag), "--task", TASK, "--joint-map", JOINT_MAP, "--out", str(tmp_path / "d")]
    assert cli.main(args) == 2
    line = _one_line(capsys.readouterr().err)
    assert f"lasts {1.5 + horizon:g} s" in line and f"horizon of {horizon:g} s" in line, line
    assert "--start/--end" in line, line
    hint = re.search(r"--start (\S+) --end (\S+)$", line)
    assert hint, line
    start, end = float(hint.group(1)), float(hint.group(2))
    assert 0.9 <= start <= 1.0 and end == pytest.approx(start + horizon)
    assert not (tmp_path / "d").exists()
    assert cli.main([*args, "--start", "1.0", "--end", f"{1.0 + horizon:g}"]) == 0, capsys.readouterr().err
    assert "success True" in capsys.readouterr().out
    _, _, recorded = foreign_recording(TASK)
    np.testing.assert_allclose(
        demos.load_source(get_task(TASK), tmp_path / "d" / f"{TASK}_source").actuator_targets,
        executed(get_task(TASK), recorded),
        atol=1e-2,
    )


def test_a_recording_shorter_than_the_horizon_holds_its_last_posture(tmp_path: Path) -> None:
    task = get_task(TASK)
    bag = _bag(tmp_path)
    demo = demo_import.import_demo(bag, task, joint_map=demo_import.parse_joint_map(JOINT_MAP), end=1.0)
    kept = int(round(1.0 / scene_facts(task).control_dt))
    held = task.steps - kept
    assert held > 0 and demo.held_steps == held and demo.stop == pytest.approx(1.0)
    _, _, recorded = foreign_recording(TASK)
    np.testing.assert_allclose(demo.postures[:kept], recorded[:kept], atol=5e-3)
    assert np.array_equal(demo.postures[kept:], np.tile(demo.postures[kept - 1], (held, 1)))
    assert demo.home_offset == pytest.approx(0.0, abs=1e-12) and f"({held} held at the last posture)" in demo.summary(
        bag
    )


def test_a_recording_that_does_not_complete_the_task_is_refused_with_d_unless_forced(tmp_path: Path, capsys) -> None:
    task = get_task(TASK)
    times = np.arange(0, int(round(task.steps * scene_facts(task).control_dt / 0.004)) + 1) * 0.004
    still = np.tile(np.append(task.home, 0.04), (len(times), 1))
    bag = write_joint_state_bag(tmp_path / "still", times, FR3 + ["fr3_finger_joint1"], still)
    out = tmp_path / "d"
    args = ["demos", "import", str(bag), "--task", TASK, "--joint-map", JOINT_MAP, "--out", str(out)]
    assert cli.main(args) == 2
    line = _one_line(capsys.readouterr().err)
    assert f"d = {task.distance(task.from_unit(task.initial)):.4g} deg" in line and "d <= 5 deg" in line, line
    assert "--force" in line and not out.exists()
    assert cli.main([*args, "--force"]) == 0
    printed = capsys.readouterr()
    assert "does not complete the task" in printed.err and "success False" in printed.out
    record = demos.load_source(task, out / f"{TASK}_source")
    np.testing.assert_allclose(record.actuator_targets, np.tile(task.home, (task.steps, 1)))


def test_a_kitchen_recording_is_held_against_gravity_and_judged_by_the_benchmark_too(tmp_path: Path, capsys) -> None:
    """Gravity on: each target is the posture plus its gravity load over kp, so a recording that
    stays at home holds the arm there once the limit filter has eased that offset in (without the
    offset it sags); and the benchmark's judge speaks."""
    task = get_task("kitchen_microwave")
    names = FR3 + ["fr3_finger_joint1", "fr3_finger_joint2"]
    times = np.arange(int(round(task.steps * scene_facts(task).control_dt / 0.01)) + 1) * 0.01  # the horizon, at 100 Hz
    bag = write_joint_state_bag(tmp_path / "still", times, names, np.tile(task.home, (len(times), 1)))
    joint_map = ",".join(f"{r}:{m}" for r, m in zip(names, task.joint_names, strict=True))
    assert demo_import.parse_joint_map(joint_map, task.joint_names) == dict(zip(names, task.joint_names, strict=True))
    assert demo_import.parse_joint_map("a:b:c") == {"a": "b:c"}  # a model name with a colon, by default
    demo = demo_import.import_demo(bag, task, joint_map=demo_import.parse_joint_map(joint_map, task.joint_names))
    held = replay(task, demo.actions, np.zeros(6)).robot_qpos
    sagged = replay(task, demo.postures, np.zeros(6)).robot_qpos
    settled = slice(task.steps // 2, None)  # after the limit filter has eased the first target in
    assert np.abs(held[settled] - task.home).max() < 2e-3 < 0.01 < np.abs(sagged[settled] - task.home).max()
    assert demo.benchmark is not None and not demo.benchmark.success and not demo.completes
    assert (
        cli.main(
            ["demos", "import", str(bag), "--task", task.name, "--joint-map", joint_map, "--out", str(tmp_path / "d")]
        )
        == 2
    )
    line = _one_line(capsys.readouterr().err)
    assert "d = " in line and "the benchmark's judge (microwave) finds distance" in line, line


def test_a_task_joint_missing_from_the_recording_is_named(tmp_path: Path, capsys) -> None:
    bag = _bag(tmp_path)
    partial = JOINT_MAP.rsplit(",", 1)[0]  # fr3_joint7 left unmapped
    assert (
        cli.main(["demos", "import", str(bag), "--task", TASK, "--joint-map", partial, "--out", str(tmp_path / "d")])
        == 2
    )
    line = _one_line(capsys.readouterr().err)
    assert "joint panda_joint7;" in line and "panda_joint6" not in line, line
    assert (
        "it has: fr3_joint1, fr3_joint2, fr3_joint3, fr3_joint4, fr3_joint5, fr3_joint6, fr3_joint7, "
        "fr3_finger_joint1" in line
    ), line


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--joint-map", "fr3_joint1=panda_joint1"], "is not recorded:model"),
        (["--joint-map", "fr3_joint1:panda_joint1,fr3_joint2:panda_joint1"], "both mapped to panda_joint1"),
        (["--joint-map", "fr3_joint1:panda_joint9"], "task open_door has no such joint"),
        (["--joint-map", JOINT_MAP, "--topic", "/robot/joint_states"], "no JointState message on /robot/joint_states"),
        (["--joint-map", JOINT_MAP, "--start", "2"], "--start 2 s is not before the recording's end"),
        (["--joint-map", JOINT_MAP, "--start", "1", "--end", "0.5"], "must be after --start"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, capsys, extra: list[str], words: str) -> None:
    bag = _bag(tmp_path)
    assert cli.main(["demos", "import", str(bag), "--task", TASK, "--out", str(tmp_path / "d"), *extra]) == 2
    assert words in _one_line(capsys.readouterr().err)
    assert not (tmp_path / "d").exists()


def test_what_is_not_a_joint_state_bag_is_refused(tmp_path: Path, capsys) -> None:
    (tmp_path / "empty").mkdir()
    (tmp_path / "notes.txt").write_text("no bag")
    for path, words in (
        (tmp_path / "empty", "not a rosbag2 MCAP bag"),
        (tmp_path / "nowhere", "no such bag"),
        (tmp_path / "notes.txt", "not an .mcap file"),
    ):
        assert cli.main(["demos", "import", str(path), "--task", TASK, "--out", str(tmp_path / "d")]) == 2
        line = _one_line(capsys.readouterr().err)
        assert "cannot read the recording" in line and words in line, line


def test_an_existing_bag_is_replaced_only_with_force(tmp_path: Path, capsys) -> None:
    args = ["demos", "import", str(_bag(tmp_path)), "--task", TASK, "--joint-map", JOINT_MAP, "--out", str(tmp_path)]
    assert cli.main(args) == 0
    written = tmp_path / f"{TASK}_source"
    first = sorted((p.name, p.stat().st_mtime_ns) for p in written.iterdir())
    capsys.readouterr()
    assert cli.main(args) == 2
    assert f"{written} already exists: pass --force" in _one_line(capsys.readouterr().err)
    assert sorted((p.name, p.stat().st_mtime_ns) for p in written.iterdir()) == first
    assert cli.main([*args, "--force"]) == 0
    assert sorted((p.name, p.stat().st_mtime_ns) for p in written.iterdir()) != first
    demos.load_source(get_task(TASK), written)


def test_the_default_path_is_the_tasks_own_bag_and_not_replaced_without_force(tmp_path: Path, capsys) -> None:
    task = get_task(TASK)
    before = sorted((p.name, p.stat().st_mtime_ns) for p in task.source_bag.iterdir())
    assert cli.main(["demos", "import", str(_bag(tmp_path)), "--task", TASK, "--joint-map", JOINT_MAP]) == 2
    assert f"{task.source_bag} already exists" in _one_line(capsys.readouterr().err)
    assert sorted((p.name, p.stat().st_mtime_ns) for p in task.source_bag.iterdir()) == before
    assert demo_import.demo_path(task) == task.source_bag
    assert demo_import.demo_path(task, tmp_path) == tmp_path / f"{TASK}_source"


def test_demos_without_import_is_the_built_in_demonstrations_command() -> None:
    from ros_difftransfer.cli import build_parser, tasks

    parser = build_parser()
    old = parser.parse_args(["demos", "--task", "open_door", "--force"])
    assert old.fn is tasks.cmd_demos and old.task == ["open_door"] and old.force and old.demos_command is None
    new = parser.parse_args(["demos", "import", "b", "--task", "open_door", "--joint-map", "a:b", "--start", "1"])
    assert new.fn is tasks.cmd_demos_import and new.task == "open_door" and new.joint_map == ["a:b"]
    assert (new.topic, new.start, new.end, new.out, new.force) == ("/joint_states", 1.0, None, None, False)
