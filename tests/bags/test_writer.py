"""Tests of ros_difftransfer.bags.writer: the bags of a run and of a demonstration, and the raw writer.

Each bag written is read back by independent readers (mcap, rosbags) as well as by the project's.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from bag_support import JOINTS, START, assert_frames_equal, make_actions, make_joints
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader

from ros_difftransfer import bags
from ros_difftransfer.bags import (
    TOPIC_ACTIONS,
    TOPIC_JOINT_STATES,
    TOPIC_JOINT_TRAJECTORY,
    TOPIC_PATH,
    TOPIC_PROGRESS,
    TOPIC_SOURCE_ACTIONS,
    TOPIC_SUMMARY,
    BagError,
    HopRecord,
    RawBagWriter,
)


def test_result_bag_layout(result_bag: dict) -> None:
    path = result_bag["path"]
    assert path.is_dir()
    assert sorted(p.name for p in path.iterdir()) == ["metadata.yaml", "run_0.mcap"]


def test_actions_round_trip(result_bag: dict) -> None:
    got = bags.read_actions(result_bag["path"])
    assert got == result_bag["actions"]
    assert got.actuator_targets.shape == (7, 3)
    assert bags.read_actions(result_bag["path"], topic=TOPIC_SOURCE_ACTIONS) == result_bag["source"]
    assert result_bag["actions"] != result_bag["source"]  # the equality above is not vacuous


def test_hops_and_summary_round_trip(result_bag: dict) -> None:
    assert bags.read_hops(result_bag["path"]) == result_bag["hops"]
    assert bags.read_summary(result_bag["path"]) == result_bag["summary"]


def test_joint_states_round_trip(result_bag: dict) -> None:
    assert_frames_equal(bags.read_joint_states(result_bag["path"]), result_bag["joints"])


def test_the_joint_trajectory_is_the_actions_under_the_robots_names(tmp_path: Path) -> None:
    act = make_actions(2, steps=7)
    robot = ["fr3_joint1", "fr3_joint2", "fr3_joint3"]
    path = bags.write_result_bag(tmp_path / "run", actions=act, robot_joint_names=robot, start_ns=START)
    traj = bags.read_joint_trajectory(path)
    assert traj.joint_names == robot
    np.testing.assert_array_equal(traj.positions, act.actuator_targets)
    np.testing.assert_allclose(traj.times, act.control_dt * np.arange(1, 8), rtol=0, atol=1e-9)
    assert bags.topic_qos(path)[TOPIC_JOINT_TRAJECTORY][0].durability.name == "TRANSIENT_LOCAL"
    with pytest.raises(ValueError, match="2 joint names for 3 actuated joints"):
        bags.write_result_bag(tmp_path / "bad", actions=act, robot_joint_names=robot[:2])
    assert not (tmp_path / "bad").exists()


def test_demo_bag(tmp_path: Path) -> None:
    act, joints = make_actions(3), make_joints(6, dt=0.25)
    path = bags.write_demo_bag(tmp_path / "demo", act, joints, start_ns=START)
    info = bags.bag_info(path)
    assert {t["name"]: t["count"] for t in info["topics"]} == {TOPIC_ACTIONS: 1, TOPIC_JOINT_STATES: 6}
    assert bags.read_actions(path) == act
    assert_frames_equal(bags.read_joint_states(path), joints)
    assert bags.read_hops(path) == []
    assert bags.read_summary(path) is None
    with pytest.raises(BagError, match="source_actions"):
        bags.read_actions(path, topic=TOPIC_SOURCE_ACTIONS)
    with pytest.raises(BagError, match="has type sensor_msgs/msg/JointState"):
        bags.read_actions(path, topic=TOPIC_JOINT_STATES)


def test_independent_mcap_reader(result_bag: dict) -> None:
    mcap_file = result_bag["path"] / "run_0.mcap"
    with mcap_file.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None
        topic_of = {cid: ch.topic for cid, ch in summary.channels.items()}
        stat_counts = {topic_of[cid]: n for cid, n in summary.statistics.channel_message_counts.items()}
        decoded: dict[str, list] = {}
        for schema, channel, message, msg in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg"
            assert channel.message_encoding == "cdr"
            assert (
                schema.name
                == {
                    TOPIC_ACTIONS: bags.TYPE_ACTION_SEQUENCE,
                    TOPIC_SOURCE_ACTIONS: bags.TYPE_ACTION_SEQUENCE,
                    TOPIC_PATH: bags.TYPE_TRANSFER_PATH,
                    TOPIC_PROGRESS: bags.TYPE_PATH_HOP,
                    TOPIC_SUMMARY: bags.TYPE_TRANSFER_SUMMARY,
                    TOPIC_JOINT_STATES: bags.TYPE_JOINT_STATE,
                    TOPIC_JOINT_TRAJECTORY: bags.TYPE_JOINT_TRAJECTORY,
                }[channel.topic]
            )
            decoded.setdefault(channel.topic, []).append((message.log_time, msg))
        for ch in summary.channels.values():
            assert {"offered_qos_profiles", "topic_type_hash"} <= set(ch.metadata)
            schema = summary.schemas[ch.schema_id]
            assert ch.metadata["topic_type_hash"] == bags.typestore().hash_rihs01(schema.name)
            assert yaml.safe_load(ch.metadata["offered_qos_profiles"])[0]["reliability"] == "reliable"

    want_counts = {
        TOPIC_ACTIONS: 1,
        TOPIC_SOURCE_ACTIONS: 1,
        TOPIC_PATH: 1,
        TOPIC_PROGRESS: 3,
        TOPIC_SUMMARY: 1,
        TOPIC_JOINT_STATES: 4,
        TOPIC_JOINT_TRAJECTORY: 1,
    }
    assert stat_counts == want_counts
    assert {k: len(v) for k, v in decoded.items()} == want_counts

    act = result_bag["actions"]
    ts, msg = decoded[TOPIC_ACTIONS][0]
    assert ts == START
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == divmod(START, 10**9)
    assert msg.task == act.task and msg.scene_sha256 == act.scene_sha256
    assert list(msg.joint_names) == JOINTS and msg.steps == 7
    np.testing.assert_array_equal(np.array(msg.actuator_targets), act.actuator_targets.reshape(-1))
    np.testing.assert_array_equal(np.array(msg.delta), act.delta)
    np.testing.assert_array_equal(np.array(msg.initial_qvel), act.initial_qvel)

    _, traj = decoded[TOPIC_JOINT_TRAJECTORY][0]
    assert list(traj.joint_names) == JOINTS and len(traj.points) == 7
    assert (traj.header.stamp.sec, traj.header.stamp.nanosec) == (0, 0)  # a controller starts it on receipt
    for k, point in enumerate(traj.points):
        np.testing.assert_array_equal(np.array(point.positions), act.actuator_targets[k])
        assert point.time_from_start.sec * 10**9 + point.time_from_start.nanosec == round(
            (k + 1) * act.control_dt * 1e9
        )

    _, path_msg = decoded[TOPIC_PATH][0]
    assert path_msg.method == "diff_transfer" and path_msg.task == act.task
    np.testing.assert_array_equal(np.array(path_msg.delta_target), result_bag["summary"].delta_target)
    assert [h.hop_index for h in path_msg.hops] == [0, 1, 2]
    assert [h.accepted for h in path_msg.hops] == [True, False, True]
    assert [h.q_value for h in path_msg.hops] == [h.q_value for h in result_bag["hops"]]
    assert [m.iterations for _, m in decoded[TOPIC_PROGRESS]] == [10, 11, 12]

    _, s = decoded[TOPIC_SUMMARY][0]
    assert (s.seed, s.success, s.rollouts, s.distance_unit, s.params_yaml) == (
        -3,
        True,
        456,
        "deg",
        "lr: 0.01\nhops: 4\n",
    )
    assert (s.distance, s.distance_mjx, s.reason) == (1.5, 1.25, "reached target")

    joints = result_bag["joints"]
    assert [t for t, _ in decoded[TOPIC_JOINT_STATES]] == [START + round(f.t * 1e9) for f in joints]
    for (_, m), f in zip(decoded[TOPIC_JOINT_STATES], joints, strict=True):
        assert list(m.name) == JOINTS
        np.testing.assert_array_equal(np.array(m.position), f.position)


def test_metadata_yaml_version9_with_qos(result_bag: dict) -> None:
    meta = yaml.safe_load((result_bag["path"] / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["run_0.mcap"]
    assert info["message_count"] == 12
    assert info["starting_time"]["nanoseconds_since_epoch"] == START
    assert info["duration"]["nanoseconds"] == 30_000_000
    by_topic = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert set(by_topic) == {
        TOPIC_ACTIONS,
        TOPIC_SOURCE_ACTIONS,
        TOPIC_PATH,
        TOPIC_PROGRESS,
        TOPIC_SUMMARY,
        TOPIC_JOINT_STATES,
        TOPIC_JOINT_TRAJECTORY,
    }
    for name, t in by_topic.items():
        tm = t["topic_metadata"]
        assert tm["serialization_format"] == "cdr"
        assert tm["type_description_hash"].startswith("RIHS01_")
        (qos,) = tm["offered_qos_profiles"]
        assert qos["reliability"] == "reliable"
        want = (
            "transient_local"
            if name in (TOPIC_ACTIONS, TOPIC_SOURCE_ACTIONS, TOPIC_PATH, TOPIC_SUMMARY, TOPIC_JOINT_TRAJECTORY)
            else "volatile"
        )
        assert qos["durability"] == want
    # rosbags' directory reader matches channel QoS against metadata.yaml: it must see all.
    with Reader(result_bag["path"]) as reader:
        seen: dict[str, int] = {}
        for conn, _, _ in reader.messages():
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
    assert seen == {k: v["message_count"] for k, v in by_topic.items()}


def test_refuses_to_overwrite(tmp_path: Path) -> None:
    act = make_actions()
    first = bags.write_result_bag(tmp_path / "bag", actions=act, start_ns=START)
    before = {p.name: p.read_bytes() for p in first.iterdir()}
    with pytest.raises(FileExistsError, match="refusing to overwrite"):
        bags.write_result_bag(first, actions=make_actions(5))
    with pytest.raises(FileExistsError):
        bags.write_demo_bag(first, act)
    with pytest.raises(FileExistsError):
        RawBagWriter(first, {"/x": "std_msgs/msg/String"})
    assert {p.name: p.read_bytes() for p in first.iterdir()} == before
    empty = tmp_path / "empty_dir"
    empty.mkdir()
    with pytest.raises(FileExistsError):
        bags.write_demo_bag(empty, act)
    assert list(empty.iterdir()) == []
    a_file = tmp_path / "file.txt"
    a_file.write_text("keep me")
    with pytest.raises(FileExistsError):
        bags.write_result_bag(a_file, actions=act)
    assert a_file.read_text() == "keep me"


def test_failed_write_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    bad_hop = HopRecord(-1, np.zeros(6), 1, 0.0, 0.0, True, 0.0)  # uint32 cannot hold -1
    with pytest.raises(ValueError):
        bags.write_result_bag(tmp_path / "bad", actions=make_actions(), hops=[bad_hop])
    assert not (tmp_path / "bad").exists()

    def disk_full(self: RawBagWriter, topic: str, ts: int, raw: bytes) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(RawBagWriter, "write", disk_full)
    with pytest.raises(OSError, match="No space"):
        bags.write_result_bag(tmp_path / "full", actions=make_actions())
    assert not (tmp_path / "full").exists()  # the half-written bag this call made is removed


def test_raw_bag_writer(tmp_path: Path) -> None:
    store = bags.typestore()
    path = tmp_path / "rec"
    js_raw = [bags.encode_record(f, START + i)[1] for i, f in enumerate(make_joints(6))]
    act_raw = bags.encode_record(make_actions(), START)[1]
    str_raw = bytes(store.serialize_cdr(store.types["std_msgs/msg/String"](data="hi"), "std_msgs/msg/String"))
    with RawBagWriter(
        path,
        {TOPIC_JOINT_STATES: "sensor_msgs/msg/JointState", TOPIC_ACTIONS: bags.TYPE_ACTION_SEQUENCE},
        latched=[TOPIC_ACTIONS],
    ) as w:
        w.write(TOPIC_ACTIONS, START, act_raw)
        for i, raw in enumerate(js_raw):
            w.write(TOPIC_JOINT_STATES, START + i * 1000, raw)
        w.add_topic("/chatter", "std_msgs/msg/String")  # discovered while recording
        w.write("/chatter", START + 10, str_raw)
        with pytest.raises(KeyError, match="not declared"):
            w.write("/nope", START, str_raw)
        with pytest.raises(ValueError, match="not serialized CDR"):
            w.write("/chatter", START, b"hello world")
        with pytest.raises(TypeError):
            w.write("/chatter", START, "text")  # type: ignore[arg-type]
    assert w.counts == {TOPIC_JOINT_STATES: 6, TOPIC_ACTIONS: 1, "/chatter": 1}

    # rosbags' directory reader (which matches channel QoS to metadata.yaml) sees everything.
    with Reader(path) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == w.counts
        got: dict[str, list[bytes]] = {}
        for conn, _, raw in reader.messages():
            got.setdefault(conn.topic, []).append(bytes(raw))
    assert got[TOPIC_JOINT_STATES] == js_raw
    assert got[TOPIC_ACTIONS] == [act_raw] and got["/chatter"] == [str_raw]
    assert bags.read_actions(path) == make_actions()

    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    by_topic = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in meta["topics_with_message_count"]}
    assert by_topic[TOPIC_ACTIONS]["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert by_topic[TOPIC_JOINT_STATES]["offered_qos_profiles"][0]["durability"] == "volatile"
    assert meta["ros_distro"] == "jazzy"
    with (path / "rec_0.mcap").open("rb") as fh:
        (record,) = [m for m in make_reader(fh).iter_metadata() if m.name == "rosbag2"]
        assert "ros_distro: jazzy" in record.metadata["serialized_metadata"]
        fh.seek(0)
        summary = make_reader(fh).get_summary()
    for ch in summary.channels.values():
        msgtype = summary.schemas[ch.schema_id].name
        assert ch.metadata["topic_type_hash"] == store.hash_rihs01(msgtype)
        assert by_topic[ch.topic]["type_description_hash"] == store.hash_rihs01(msgtype)


def test_raw_bag_writer_rejects_bad_types(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="package/msg/Name"):
        RawBagWriter(tmp_path / "a", {"/x": "sensor_msgs/JointState"})
    with pytest.raises(ValueError, match="msgdefs"):
        RawBagWriter(tmp_path / "b", {"/x": "unknown_pkg/msg/Thing"})
    with pytest.raises(ValueError, match="absolute"):
        RawBagWriter(tmp_path / "c", {"x": "std_msgs/msg/String"})
    assert list(tmp_path.iterdir()) == []  # nothing created by the refused writers


def test_raw_bag_writer_custom_msgdef(tmp_path: Path) -> None:
    defs = {"my_pkg/msg/Ping": "uint32 seq\nstring note\n"}
    with RawBagWriter(tmp_path / "p", {"/ping": "my_pkg/msg/Ping"}, msgdefs=defs) as w:
        w.write("/ping", START, b"\x00\x01\x00\x00" + (7).to_bytes(4, "little") + (3).to_bytes(4, "little") + b"hi\x00")
    with (tmp_path / "p" / "p_0.mcap").open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        ((_, ch, _, msg),) = list(reader.iter_decoded_messages())
    assert (msg.seq, msg.note) == (7, "hi")
    assert ch.metadata["topic_type_hash"].startswith("RIHS01_")


def test_raw_bag_writer_add_topic_takes_qos_and_msgdef(tmp_path: Path) -> None:
    """A recorder meets topics one by one: each brings its offered QoS and maybe a new type."""
    with RawBagWriter(tmp_path / "late", {}) as w:
        w.add_topic(
            "/ping", "my_pkg/msg/Ping", qos=bags.make_qos(reliable=False, depth=3), msgdef="uint32 seq\nstring note\n"
        )
        w.write("/ping", START, b"\x00\x01\x00\x00" + (7).to_bytes(4, "little") + (3).to_bytes(4, "little") + b"hi\x00")
    meta = yaml.safe_load((tmp_path / "late" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    (topic,) = meta["topics_with_message_count"]
    profile = topic["topic_metadata"]["offered_qos_profiles"][0]
    assert topic["message_count"] == 1 and profile["reliability"] == "best_effort" and profile["depth"] == 3


def test_raw_bag_writer_keeps_data_when_body_raises(tmp_path: Path) -> None:
    raw = bags.encode_record(make_joints(1)[0], START)[1]
    with pytest.raises(RuntimeError, match="boom"):
        with RawBagWriter(tmp_path / "crash", {TOPIC_JOINT_STATES: bags.TYPE_JOINT_STATE}) as w:
            w.write(TOPIC_JOINT_STATES, START, raw)
            raise RuntimeError("boom")
    info = bags.bag_info(tmp_path / "crash")
    assert info["complete"] is True and info["message_count"] == 1


def test_metadata_is_written_at_open_and_each_flush(tmp_path: Path) -> None:
    from ros_difftransfer.bags.sources import scan_mcap

    path = tmp_path / "live"
    writer = bags.RawBagWriter(path, {bags.TOPIC_ACTIONS: bags.TYPE_ACTION_SEQUENCE})
    writer.open()
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == 0 and meta["ros_distro"] == "jazzy"
    assert [t["topic_metadata"]["name"] for t in meta["topics_with_message_count"]] == [bags.TOPIC_ACTIONS]
    for i in range(3):
        writer.write(bags.TOPIC_ACTIONS, START + i, bags.encode_record(make_actions(i), START + i)[1])
    assert scan_mcap(path / "live_0.mcap").messages == []  # still in the chunk in memory
    writer.flush()
    assert len(scan_mcap(path / "live_0.mcap").messages) == 3  # on disk, before any close
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == 3 and meta["topics_with_message_count"][0]["message_count"] == 3
    writer.close()
    assert bags.BagReader(path).complete and bags.bag_info(path)["problems"] == []


def test_flush_period_bounds_how_long_a_message_stays_in_memory(tmp_path: Path) -> None:
    from ros_difftransfer.bags.sources import scan_mcap

    with pytest.raises(ValueError, match="flush_period_s must be > 0"):
        bags.RawBagWriter(tmp_path / "bad", flush_period_s=0.0)
    path = tmp_path / "periodic"
    writer = bags.RawBagWriter(path, {bags.TOPIC_ACTIONS: bags.TYPE_ACTION_SEQUENCE}, flush_period_s=0.01)
    writer.open()
    writer.write(bags.TOPIC_ACTIONS, START, bags.encode_record(make_actions(0), START)[1])
    assert writer.unflushed_s is not None and scan_mcap(path / "periodic_0.mcap").messages == []
    time.sleep(0.02)  # the first message has now waited longer than the period: the next write flushes
    writer.write(bags.TOPIC_ACTIONS, START + 1, bags.encode_record(make_actions(1), START + 1)[1])
    assert writer.unflushed_s is None and len(scan_mcap(path / "periodic_0.mcap").messages) == 2
    writer.close()
