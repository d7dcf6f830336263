"""Tests of ros_difftransfer.bags: rosbag2 MCAP bags written and read without ROS."""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from ros_difftransfer import bags
from ros_difftransfer.bags import (
    TOPIC_ACTIONS,
    TOPIC_JOINT_STATES,
    TOPIC_PATH,
    TOPIC_PROGRESS,
    TOPIC_SOURCE_ACTIONS,
    TOPIC_SUMMARY,
    ActionRecord,
    BagError,
    BagTruncatedWarning,
    HopRecord,
    JointStateFrame,
    RawBagWriter,
    SummaryRecord,
)

START = 1_700_000_000_123_456_789
JOINTS = ["shoulder", "elbow", "wrist"]


def make_actions(seed: int = 0, steps: int = 5) -> ActionRecord:
    rng = np.random.default_rng(seed)
    return ActionRecord(
        task=f"push-{seed}",
        scene_file="scenes/push.xml",
        scene_sha256="0123456789abcdef" * 4,
        delta=rng.normal(size=6),
        control_dt=0.02,
        joint_names=list(JOINTS),
        actuator_targets=rng.normal(size=(steps, len(JOINTS))),
        initial_qpos=rng.normal(size=3),
        initial_qvel=rng.normal(size=3),
    )


def make_hops(n: int = 3) -> list[HopRecord]:
    return [
        HopRecord(hop_index=i, delta=np.arange(6) * 0.1 * (i + 1), iterations=10 + i,
                  loss=0.5 / (i + 1), distance=2.0 - i, accepted=i != 1, q_value=-1.25 * i)
        for i in range(n)
    ]


def make_summary() -> SummaryRecord:
    return SummaryRecord(
        task="push-0", method="diff_transfer", seed=-3, delta_target=np.array([0.1, 0, 0, 0, 0, 0.5]),
        success=True, iterations=123, subtasks=2, rejected=1, rollouts=456, distance=1.5,
        distance_unit="deg", wall_s=12.25, params_yaml="lr: 0.01\nhops: 4\n")


def make_joints(n: int = 4, dt: float = 0.01) -> list[JointStateFrame]:
    rng = np.random.default_rng(7)
    return [JointStateFrame(t=i * dt, names=list(JOINTS), position=rng.normal(size=3),
                            velocity=rng.normal(size=3)) for i in range(n)]


def assert_frames_equal(got: list[JointStateFrame], want: list[JointStateFrame]) -> None:
    assert len(got) == len(want)
    for g, w in zip(got, want):
        assert g.t == pytest.approx(w.t, abs=1e-9)  # stamps have 1 ns resolution
        assert g.names == w.names
        np.testing.assert_array_equal(g.position, w.position)
        np.testing.assert_array_equal(g.velocity, w.velocity)


@pytest.fixture()
def result_bag(tmp_path: Path) -> dict:
    src, act = make_actions(1), make_actions(2, steps=7)
    hops, summary, joints = make_hops(), make_summary(), make_joints()
    path = bags.write_result_bag(
        tmp_path / "run", actions=act, source=src, hops=hops, summary=summary,
        joint_states=joints, method="diff_transfer", start_ns=START)
    return {"path": path, "actions": act, "source": src, "hops": hops, "summary": summary,
            "joints": joints}


# --------------------------------------------------------------------------- round trips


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


def test_demo_bag(tmp_path: Path) -> None:
    act, joints = make_actions(3), make_joints(6, dt=0.25)
    path = bags.write_demo_bag(tmp_path / "demo", act, joints, start_ns=START)
    info = bags.bag_info(path)
    assert {t["name"]: t["count"] for t in info["topics"]} == {TOPIC_ACTIONS: 1,
                                                              TOPIC_JOINT_STATES: 6}
    assert bags.read_actions(path) == act
    assert_frames_equal(bags.read_joint_states(path), joints)
    assert bags.read_hops(path) == []
    assert bags.read_summary(path) is None
    with pytest.raises(BagError, match="source_actions"):
        bags.read_actions(path, topic=TOPIC_SOURCE_ACTIONS)
    with pytest.raises(BagError, match="has type sensor_msgs/msg/JointState"):
        bags.read_actions(path, topic=TOPIC_JOINT_STATES)


def test_hops_fall_back_to_progress(tmp_path: Path) -> None:
    """A run killed before its TransferPath still shows its attempts from /progress."""
    hops = make_hops(4)
    store = bags.typestore()
    with RawBagWriter(tmp_path / "killed", {TOPIC_PROGRESS: bags.TYPE_PATH_HOP}) as w:
        for i, hop in enumerate(hops):
            w.write(TOPIC_PROGRESS, START + i, bags.encode_record(hop)[1])
    assert bags.read_hops(tmp_path / "killed") == hops
    assert store is bags.typestore()


def test_encode_decode_every_record() -> None:
    records = [make_actions(), make_hops(1)[0], make_summary(), make_joints(1)[0]]
    types = [bags.TYPE_ACTION_SEQUENCE, bags.TYPE_PATH_HOP, bags.TYPE_TRANSFER_SUMMARY,
             bags.TYPE_JOINT_STATE]
    for record, want_type in zip(records, types):
        msgtype, raw = bags.encode_record(record, stamp_ns=START)
        assert msgtype == want_type
        assert bags.decode_record(msgtype, raw) == record


def test_record_validation() -> None:
    good = make_actions()
    with pytest.raises(ValueError, match="actuator_targets"):
        ActionRecord(**{**vars(good), "actuator_targets": np.zeros((4, 2))})
    with pytest.raises(ValueError, match="delta"):
        ActionRecord(**{**vars(good), "delta": np.zeros(5)})
    with pytest.raises(ValueError, match="initial_qpos"):
        ActionRecord(**{**vars(good), "initial_qpos": np.zeros(2)})
    with pytest.raises(ValueError, match="velocity"):
        JointStateFrame(t=0.0, names=["a", "b"], position=[1, 2], velocity=[1])
    with pytest.raises(ValueError, match="out of range"):
        bags.encode_record(HopRecord(-1, np.zeros(6), 1, 0, 0, True, 0))  # uint32 hop_index


# --------------------------------------------------------------------------- independent reader


def test_independent_mcap_reader(result_bag: dict) -> None:
    mcap_file = result_bag["path"] / "run_0.mcap"
    with mcap_file.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None
        topic_of = {cid: ch.topic for cid, ch in summary.channels.items()}
        stat_counts = {topic_of[cid]: n for cid, n in
                       summary.statistics.channel_message_counts.items()}
        decoded: dict[str, list] = {}
        for schema, channel, message, msg in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg"
            assert channel.message_encoding == "cdr"
            assert schema.name == {
                TOPIC_ACTIONS: bags.TYPE_ACTION_SEQUENCE,
                TOPIC_SOURCE_ACTIONS: bags.TYPE_ACTION_SEQUENCE,
                TOPIC_PATH: bags.TYPE_TRANSFER_PATH,
                TOPIC_PROGRESS: bags.TYPE_PATH_HOP,
                TOPIC_SUMMARY: bags.TYPE_TRANSFER_SUMMARY,
                TOPIC_JOINT_STATES: bags.TYPE_JOINT_STATE,
            }[channel.topic]
            decoded.setdefault(channel.topic, []).append((message.log_time, msg))
        for ch in summary.channels.values():
            assert {"offered_qos_profiles", "topic_type_hash"} <= set(ch.metadata)
            schema = summary.schemas[ch.schema_id]
            assert ch.metadata["topic_type_hash"] == bags.typestore().hash_rihs01(schema.name)
            assert yaml.safe_load(ch.metadata["offered_qos_profiles"])[0]["reliability"] == "reliable"

    want_counts = {TOPIC_ACTIONS: 1, TOPIC_SOURCE_ACTIONS: 1, TOPIC_PATH: 1, TOPIC_PROGRESS: 3,
                   TOPIC_SUMMARY: 1, TOPIC_JOINT_STATES: 4}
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

    _, path_msg = decoded[TOPIC_PATH][0]
    assert path_msg.method == "diff_transfer" and path_msg.task == act.task
    np.testing.assert_array_equal(np.array(path_msg.delta_target),
                                  result_bag["summary"].delta_target)
    assert [h.hop_index for h in path_msg.hops] == [0, 1, 2]
    assert [h.accepted for h in path_msg.hops] == [True, False, True]
    assert [h.q_value for h in path_msg.hops] == [h.q_value for h in result_bag["hops"]]
    assert [m.iterations for _, m in decoded[TOPIC_PROGRESS]] == [10, 11, 12]

    _, s = decoded[TOPIC_SUMMARY][0]
    assert (s.seed, s.success, s.rollouts, s.distance_unit, s.params_yaml) == (
        -3, True, 456, "deg", "lr: 0.01\nhops: 4\n")

    joints = result_bag["joints"]
    assert [t for t, _ in decoded[TOPIC_JOINT_STATES]] == [START + round(f.t * 1e9) for f in joints]
    for (_, m), f in zip(decoded[TOPIC_JOINT_STATES], joints):
        assert list(m.name) == JOINTS
        np.testing.assert_array_equal(np.array(m.position), f.position)


def test_metadata_yaml_version9_with_qos(result_bag: dict) -> None:
    meta = yaml.safe_load((result_bag["path"] / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["run_0.mcap"]
    assert info["message_count"] == 11
    assert info["starting_time"]["nanoseconds_since_epoch"] == START
    assert info["duration"]["nanoseconds"] == 30_000_000
    by_topic = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert set(by_topic) == {TOPIC_ACTIONS, TOPIC_SOURCE_ACTIONS, TOPIC_PATH, TOPIC_PROGRESS,
                             TOPIC_SUMMARY, TOPIC_JOINT_STATES}
    for name, t in by_topic.items():
        tm = t["topic_metadata"]
        assert tm["serialization_format"] == "cdr"
        assert tm["type_description_hash"].startswith("RIHS01_")
        (qos,) = tm["offered_qos_profiles"]
        assert qos["reliability"] == "reliable"
        want = "transient_local" if name in (TOPIC_ACTIONS, TOPIC_SOURCE_ACTIONS, TOPIC_PATH,
                                             TOPIC_SUMMARY) else "volatile"
        assert qos["durability"] == want
    # rosbags' directory reader matches channel QoS against metadata.yaml: it must see all.
    with Reader(result_bag["path"]) as reader:
        seen: dict[str, int] = {}
        for conn, _, _ in reader.messages():
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
    assert seen == {k: v["message_count"] for k, v in by_topic.items()}


def test_rihs01_matches_rosidl(result_bag: dict, tmp_path: Path) -> None:
    """The type hashes in the bag equal what rosidl computes from the same .msg files."""
    adapter = pytest.importorskip("rosidl_adapter.msg")
    typedesc = pytest.importorskip("rosidl_generator_type_description")
    share = Path(sys.prefix) / "share"
    if not (share / "std_msgs" / "msg" / "Header.json").exists():
        pytest.skip("std_msgs type descriptions are not installed in this environment")
    pkg_dir = bags.MSG_DIR.parent
    idl_root = tmp_path / "idl"
    (idl_root / "msg").mkdir(parents=True)
    tuples = []
    for msg in sorted(bags.MSG_DIR.glob("*.msg")):
        adapter.convert_msg_to_idl(pkg_dir, "difftransfer_interfaces", msg.relative_to(pkg_dir),
                                   idl_root / "msg")
        tuples.append(f"{idl_root}:msg/{msg.stem}.idl")
    args = tmp_path / "args.json"
    args.write_text(json.dumps({
        "package_name": "difftransfer_interfaces", "output_dir": str(tmp_path / "json"),
        "idl_tuples": tuples,
        "include_paths": [f"std_msgs:{share / 'std_msgs'}",
                          f"builtin_interfaces:{share / 'builtin_interfaces'}"]}))
    rosidl = {}
    for out in typedesc.generate_type_hash(str(args)):
        top = json.loads(Path(out).read_text())["type_hashes"][0]
        rosidl[top["type_name"]] = top["hash_string"]
    assert len(rosidl) == 4
    meta = yaml.safe_load((result_bag["path"] / "metadata.yaml").read_text())
    in_bag = {t["topic_metadata"]["type"]: t["topic_metadata"]["type_description_hash"]
              for t in meta["rosbag2_bagfile_information"]["topics_with_message_count"]}
    for msgtype, rihs in rosidl.items():
        assert bags.typestore().hash_rihs01(msgtype) == rihs
        if msgtype in in_bag:
            assert in_bag[msgtype] == rihs


# --------------------------------------------------------------------------- overwrite refusal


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


def test_readers_return_the_last_message(tmp_path: Path) -> None:
    first, last = make_actions(1), make_actions(2)
    s1, s2 = make_summary(), SummaryRecord(**{**vars(make_summary()), "success": False})
    path = tmp_path / "two"
    with RawBagWriter(path, {TOPIC_ACTIONS: bags.TYPE_ACTION_SEQUENCE,
                             TOPIC_SUMMARY: bags.TYPE_TRANSFER_SUMMARY}) as w:
        w.write(TOPIC_ACTIONS, START, bags.encode_record(first)[1])
        w.write(TOPIC_ACTIONS, START, bags.encode_record(last)[1])  # same stamp: write order
        w.write(TOPIC_SUMMARY, START + 1, bags.encode_record(s1)[1])
        w.write(TOPIC_SUMMARY, START + 2, bags.encode_record(s2)[1])
    assert bags.read_actions(path) == last
    assert bags.read_summary(path) == s2


# --------------------------------------------------------------------------- robustness


def _truncate(path: Path, fraction: float = 0.5) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])


def test_truncated_small_bag_gives_bag_error_or_data(result_bag: dict) -> None:
    path = result_bag["path"]
    _truncate(path / "run_0.mcap")
    with pytest.warns(BagTruncatedWarning, match="truncated"):
        try:
            got = bags.read_actions(path)
        except BagError as exc:
            assert "run_0.mcap" in str(exc) and "truncated" in str(exc)
        else:
            assert got == result_bag["actions"]
    info = bags.bag_info(path)
    assert info["complete"] is False
    assert any("truncated" in p and "run_0.mcap" in p for p in info["problems"])
    for reader in (bags.read_hops, bags.read_summary, bags.read_joint_states,
                   lambda p: list(bags.iter_raw_messages(p))):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BagTruncatedWarning)
            try:
                reader(path)
            except BagError:
                pass


def test_truncated_large_bag_reads_complete_chunks(tmp_path: Path) -> None:
    # ~2 MiB of joint states: several 1 MiB chunks, so half the file holds whole chunks.
    joints = [JointStateFrame(t=i * 1e-3, names=[f"j{k}" for k in range(7)],
                              position=np.full(7, float(i)), velocity=np.full(7, -float(i)))
              for i in range(12000)]
    path = bags.write_result_bag(tmp_path / "big", actions=make_actions(), joint_states=joints,
                                 start_ns=START)
    _truncate(path / "big_0.mcap")
    with pytest.warns(BagTruncatedWarning):
        got = bags.read_joint_states(path)
    assert 0 < len(got) < len(joints)
    assert_frames_equal(got, joints[: len(got)])
    with pytest.warns(BagTruncatedWarning):
        assert bags.read_actions(path) == make_actions()  # written at t=0, in the first chunk
    info = bags.bag_info(path)
    counts = {t["name"]: t["count"] for t in info["topics"]}
    assert counts[TOPIC_JOINT_STATES] == len(got)
    assert any("metadata.yaml lists 12000" in p for p in info["problems"])


def test_missing_metadata_reads_mcap_directly(result_bag: dict) -> None:
    path = result_bag["path"]
    (path / "metadata.yaml").unlink()
    assert bags.read_actions(path) == result_bag["actions"]
    assert bags.read_hops(path) == result_bag["hops"]
    assert bags.read_actions(path / "run_0.mcap") == result_bag["actions"]
    info = bags.bag_info(path)
    assert info["message_count"] == 11 and info["complete"] is False
    assert any("metadata.yaml is missing" in p for p in info["problems"])


def test_missing_metadata_and_truncated(result_bag: dict) -> None:
    path = result_bag["path"]
    (path / "metadata.yaml").unlink()
    _truncate(path / "run_0.mcap", 0.3)
    with pytest.warns(BagTruncatedWarning):
        try:
            bags.read_summary(path)
        except BagError as exc:
            assert "run_0.mcap" in str(exc)


@pytest.mark.parametrize("case", ["nonexistent", "empty_dir", "empty_mcap", "garbage_mcap",
                                  "metadata_lists_missing_file"])
def test_unreadable_bags_raise_bag_error(tmp_path: Path, case: str) -> None:
    target = tmp_path / "bag"
    if case == "empty_dir":
        target.mkdir()
    elif case in ("empty_mcap", "garbage_mcap"):
        target.mkdir()
        (target / "bag_0.mcap").write_bytes(b"" if case == "empty_mcap" else b"not an mcap" * 9)
    elif case == "metadata_lists_missing_file":
        bags.write_demo_bag(target, make_actions(), start_ns=START)
        (target / "bag_0.mcap").unlink()
    with pytest.raises(BagError) as err:
        bags.read_actions(target)
    assert str(target) in str(err.value)
    with pytest.raises(BagError):
        bags.bag_info(target)
    if case == "nonexistent":
        assert isinstance(err.value, FileNotFoundError)


def test_qos_mismatch_is_survived_and_reported(result_bag: dict) -> None:
    """The note's trap: rosbags reads 0 messages when metadata.yaml QoS differs from the MCAP."""
    path = result_bag["path"]
    meta_file = path / "metadata.yaml"
    meta = yaml.safe_load(meta_file.read_text())
    for t in meta["rosbag2_bagfile_information"]["topics_with_message_count"]:
        if t["topic_metadata"]["name"] == TOPIC_ACTIONS:
            t["topic_metadata"]["offered_qos_profiles"][0]["reliability"] = "best_effort"
    meta_file.write_text(yaml.safe_dump(meta))
    with Reader(path) as reader:  # shows the trap is real for this bag
        assert not [c for c, _, _ in reader.messages() if c.topic == TOPIC_ACTIONS]
    assert bags.read_actions(path) == result_bag["actions"]
    info = bags.bag_info(path)
    assert any("offered_qos_profiles" in p and TOPIC_ACTIONS in p for p in info["problems"])


# --------------------------------------------------------------------------- foreign / raw bags


def test_bag_written_by_rosbags_with_standard_type(tmp_path: Path) -> None:
    store = get_typestore(Stores.ROS2_JAZZY)
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    path = tmp_path / "foreign"
    stamps = [START + i * 50_000_000 for i in range(5)]
    raws = []
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/robot/joint_states", "sensor_msgs/msg/JointState",
                                     typestore=store)
        for i, ts in enumerate(stamps):
            msg = JointState(header=Header(stamp=Time(sec=ts // 10**9, nanosec=ts % 10**9),
                                           frame_id="base"),
                             name=["a", "b"], position=np.array([i, -i], dtype=float),
                             velocity=np.zeros(0), effort=np.zeros(0))
            raw = bytes(store.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
            raws.append(raw)
            writer.write(conn, ts, raw)
    assert (path / "foreign.mcap").exists()  # rosbags' own naming, found via metadata.yaml

    got = list(bags.iter_raw_messages(path))
    assert [(t, ty, ts) for t, ty, ts, _ in got] == [
        ("/robot/joint_states", "sensor_msgs/msg/JointState", ts) for ts in stamps]
    assert [raw for *_, raw in got] == raws
    assert list(bags.iter_raw_messages(path, topics=["/other"])) == []

    info = bags.bag_info(path)
    assert info["message_count"] == 5
    assert info["topics"] == [{"name": "/robot/joint_states", "type": "sensor_msgs/msg/JointState",
                               "count": 5, "serialization_format": "cdr"}]
    assert info["start_ns"] == stamps[0] and info["end_ns"] == stamps[-1]
    assert info["duration_s"] == pytest.approx(0.2)
    assert info["storage"] == "mcap" and info["version"] == 9 and info["complete"] is True
    assert info["problems"] == []
    text = bags.format_bag_info(info)
    assert "Messages:          5" in text
    assert "Topic: /robot/joint_states | Type: sensor_msgs/msg/JointState | Count: 5" in text
    assert "Duration:          0.200000000s" in text

    frames = bags.read_joint_states(path, topic="/robot/joint_states")
    assert [f.t for f in frames] == pytest.approx([0, 0.05, 0.1, 0.15, 0.2])
    np.testing.assert_array_equal(frames[3].position, [3, -3])


def test_iter_raw_messages_time_order_and_filter(result_bag: dict) -> None:
    msgs = list(bags.iter_raw_messages(result_bag["path"]))
    assert len(msgs) == 11
    stamps = [ts for _, _, ts, _ in msgs]
    assert stamps == sorted(stamps)
    only = list(bags.iter_raw_messages(result_bag["path"], topics=[TOPIC_PROGRESS]))
    assert [t for t, *_ in only] == [TOPIC_PROGRESS] * 3
    assert [bags.decode_record(ty, raw) for _, ty, _, raw in only] == result_bag["hops"]


def test_raw_bag_writer(tmp_path: Path) -> None:
    store = bags.typestore()
    path = tmp_path / "rec"
    js_raw = [bags.encode_record(f, START + i)[1] for i, f in enumerate(make_joints(6))]
    act_raw = bags.encode_record(make_actions(), START)[1]
    str_raw = bytes(store.serialize_cdr(store.types["std_msgs/msg/String"](data="hi"),
                                        "std_msgs/msg/String"))
    with RawBagWriter(path, {TOPIC_JOINT_STATES: "sensor_msgs/msg/JointState",
                             TOPIC_ACTIONS: bags.TYPE_ACTION_SEQUENCE},
                      latched=[TOPIC_ACTIONS]) as w:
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
    by_topic = {t["topic_metadata"]["name"]: t["topic_metadata"]
                for t in meta["topics_with_message_count"]}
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
        w.write("/ping", START, b"\x00\x01\x00\x00" + (7).to_bytes(4, "little")
                + (3).to_bytes(4, "little") + b"hi\x00")
    with (tmp_path / "p" / "p_0.mcap").open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        (_, ch, _, msg), = list(reader.iter_decoded_messages())
    assert (msg.seq, msg.note) == (7, "hi")
    assert ch.metadata["topic_type_hash"].startswith("RIHS01_")


def test_raw_bag_writer_add_topic_takes_qos_and_msgdef(tmp_path: Path) -> None:
    """A recorder meets topics one by one: each brings its offered QoS and maybe a new type."""
    with RawBagWriter(tmp_path / "late", {}) as w:
        w.add_topic("/ping", "my_pkg/msg/Ping", qos=bags.make_qos(reliable=False, depth=3),
                    msgdef="uint32 seq\nstring note\n")
        w.write("/ping", START, b"\x00\x01\x00\x00" + (7).to_bytes(4, "little")
                + (3).to_bytes(4, "little") + b"hi\x00")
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
