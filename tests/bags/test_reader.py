"""Tests of ros_difftransfer.bags.reader: reading back, bags of other writers, and killed writers."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from bag_support import (
    START,
    assert_frames_equal,
    make_actions,
    make_hops,
    make_summary,
    truncate,
    write_foreign_bag,
)
from rosbags.rosbag2 import Reader

from ros_difftransfer import bags
from ros_difftransfer.bags import (
    TOPIC_ACTIONS,
    TOPIC_JOINT_STATES,
    TOPIC_PROGRESS,
    TOPIC_SUMMARY,
    BagError,
    BagTruncatedWarning,
    JointStateFrame,
    RawBagWriter,
    SummaryRecord,
)


def test_hops_fall_back_to_progress(tmp_path: Path) -> None:
    """A run killed before its TransferPath still shows its attempts from /progress."""
    hops = make_hops(4)
    store = bags.typestore()
    with RawBagWriter(tmp_path / "killed", {TOPIC_PROGRESS: bags.TYPE_PATH_HOP}) as w:
        for i, hop in enumerate(hops):
            w.write(TOPIC_PROGRESS, START + i, bags.encode_record(hop)[1])
    assert bags.read_hops(tmp_path / "killed") == hops
    assert store is bags.typestore()


def test_readers_return_the_last_message(tmp_path: Path) -> None:
    first, last = make_actions(1), make_actions(2)
    s1, s2 = make_summary(), SummaryRecord(**{**vars(make_summary()), "success": False})
    path = tmp_path / "two"
    with RawBagWriter(path, {TOPIC_ACTIONS: bags.TYPE_ACTION_SEQUENCE, TOPIC_SUMMARY: bags.TYPE_TRANSFER_SUMMARY}) as w:
        w.write(TOPIC_ACTIONS, START, bags.encode_record(first)[1])
        w.write(TOPIC_ACTIONS, START, bags.encode_record(last)[1])  # same stamp: write order
        w.write(TOPIC_SUMMARY, START + 1, bags.encode_record(s1)[1])
        w.write(TOPIC_SUMMARY, START + 2, bags.encode_record(s2)[1])
    assert bags.read_actions(path) == last
    assert bags.read_summary(path) == s2


def test_truncated_small_bag_gives_bag_error_or_data(result_bag: dict) -> None:
    path = result_bag["path"]
    truncate(path / "run_0.mcap")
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
    for reader in (
        bags.read_hops,
        bags.read_summary,
        bags.read_joint_states,
        lambda p: list(bags.iter_raw_messages(p)),
    ):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BagTruncatedWarning)
            try:
                reader(path)
            except BagError:
                pass


def test_truncated_large_bag_reads_complete_chunks(tmp_path: Path) -> None:
    # ~2 MiB of joint states: several 1 MiB chunks, so half the file holds whole chunks.
    joints = [
        JointStateFrame(
            t=i * 1e-3, names=[f"j{k}" for k in range(7)], position=np.full(7, float(i)), velocity=np.full(7, -float(i))
        )
        for i in range(12000)
    ]
    path = bags.write_result_bag(tmp_path / "big", actions=make_actions(), joint_states=joints, start_ns=START)
    truncate(path / "big_0.mcap")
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
    assert info["message_count"] == 12 and info["complete"] is False
    assert any("metadata.yaml is missing" in p for p in info["problems"])


def test_missing_metadata_and_truncated(result_bag: dict) -> None:
    path = result_bag["path"]
    (path / "metadata.yaml").unlink()
    truncate(path / "run_0.mcap", 0.3)
    with pytest.warns(BagTruncatedWarning):
        try:
            bags.read_summary(path)
        except BagError as exc:
            assert "run_0.mcap" in str(exc)


@pytest.mark.parametrize(
    "case", ["nonexistent", "empty_dir", "empty_mcap", "garbage_mcap", "metadata_lists_missing_file"]
)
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


def test_bag_written_by_rosbags_with_standard_type(tmp_path: Path) -> None:
    path = tmp_path / "foreign"
    stamps, raws = write_foreign_bag(path)
    assert (path / "foreign.mcap").exists()  # rosbags' own naming, found via metadata.yaml

    got = list(bags.iter_raw_messages(path))
    assert [(t, ty, ts) for t, ty, ts, _ in got] == [
        ("/robot/joint_states", "sensor_msgs/msg/JointState", ts) for ts in stamps
    ]
    assert [raw for *_, raw in got] == raws
    assert list(bags.iter_raw_messages(path, topics=["/other"])) == []

    frames = bags.read_joint_states(path, topic="/robot/joint_states")
    assert [f.t for f in frames] == pytest.approx([0, 0.05, 0.1, 0.15, 0.2])
    np.testing.assert_array_equal(frames[3].position, [3, -3])


def test_bag_reader_exposes_topics_qos_and_messages(result_bag: dict) -> None:
    reader = bags.BagReader(result_bag["path"])
    assert reader.complete and reader.problems == [] and reader.message_count == 12
    assert reader.topics()[TOPIC_PROGRESS] == {
        "name": TOPIC_PROGRESS,
        "type": bags.TYPE_PATH_HOP,
        "count": 3,
        "serialization_format": "cdr",
    }
    assert reader.start_ns == START and reader.end_ns == START + 30_000_000
    qos = reader.qos()
    assert set(qos) == set(reader.topics())
    assert [q.durability.name for q in qos[TOPIC_ACTIONS]] == ["TRANSIENT_LOCAL"]
    assert [q.durability.name for q in qos[TOPIC_PROGRESS]] == ["VOLATILE"]
    assert [bags.decode_record(ty, raw) for _, ty, _, raw in reader.messages([TOPIC_PROGRESS])] == result_bag["hops"]


def test_topic_qos_reads_the_channels_without_metadata(result_bag: dict) -> None:
    path = result_bag["path"]
    qos = bags.topic_qos(path)
    assert qos == bags.BagReader(path).qos()
    (path / "metadata.yaml").unlink()  # a killed writer: the channels still carry the QoS
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BagTruncatedWarning)
        assert bags.topic_qos(path) == qos


def test_iter_raw_messages_time_order_and_filter(result_bag: dict) -> None:
    msgs = list(bags.iter_raw_messages(result_bag["path"]))
    assert len(msgs) == 12
    stamps = [ts for _, _, ts, _ in msgs]
    assert stamps == sorted(stamps)
    only = list(bags.iter_raw_messages(result_bag["path"], topics=[TOPIC_PROGRESS]))
    assert [t for t, *_ in only] == [TOPIC_PROGRESS] * 3
    assert [bags.decode_record(ty, raw) for _, ty, _, raw in only] == result_bag["hops"]
