"""``bag reindex``: a bag whose writer died is made whole, and rosbags reads it back.

Bags are killed the ways a recorder dies: a writer process that flushed and then called
``os._exit`` (SIGKILL-like: no footer, metadata.yaml as of the last flush), a file cut in the
middle of a record, a missing metadata.yaml. After :func:`bags.reindex` rosbags' own readers
(``rosbags.rosbag2.Reader``, ``AnyReader``) read every message of the complete records, with
the recorded types, QoS and custom data; a whole bag is left untouched.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from bag_support import START, make_actions, truncate
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader, ReaderError

from ros_difftransfer import bags
from ros_difftransfer.bags import BagError, BagNotFoundError, JointStateFrame, reindex

KILLED_WRITER = """
import os, sys
import numpy as np
from ros_difftransfer.bags import RawBagWriter, make_qos
from ros_difftransfer.bags.cdr import encode_record
from ros_difftransfer.bags.records import JointStateFrame
w = RawBagWriter(sys.argv[1], {"/joint_states": "sensor_msgs/msg/JointState"}, custom_data={"kind": "test"},
                 qos={"/joint_states": make_qos(reliable=False, depth=7)})
w.open()
for i in range(int(sys.argv[2])):
    f = JointStateFrame(t=i * 0.01, names=["a"], position=np.array([float(i)]), velocity=np.array([0.0]))
    ts = 1_700_000_000_000_000_000 + i * 10_000_000
    w.write("/joint_states", ts, encode_record(f, ts)[1])
    if i == int(sys.argv[3]):
        w.flush()
os._exit(9)
"""


def killed_bag(path: Path, written: int, flushed_at: int) -> Path:
    """A bag whose writer wrote ``written`` messages, flushed after message ``flushed_at``, then died."""
    proc = subprocess.run(
        [sys.executable, "-c", KILLED_WRITER, str(path), str(written), str(flushed_at)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 9, proc.stderr
    return path


def read_positions(path: Path) -> list[float]:
    with AnyReader([path]) as reader:
        return [float(reader.deserialize(raw, conn.msgtype).position[0]) for conn, _, raw in reader.messages()]


def test_a_killed_writer_bag_is_rebuilt_for_rosbags(tmp_path: Path) -> None:
    bag = killed_bag(tmp_path / "killed", written=200, flushed_at=119)
    assert (bag / "metadata.yaml").is_file()  # written at open and at the flush
    with pytest.raises(ReaderError, match="end magic"):
        with Reader(bag) as reader:
            list(reader.messages())
    result = reindex(bag)
    assert result.changed and result.message_count == 120 and result.counts == {"/joint_states": 120}
    assert result.backup == bag / "killed_0.mcap.orig" and result.backup.is_file()
    assert read_positions(bag) == [float(i) for i in range(120)]  # everything up to the flush, nothing after
    with Reader(bag) as reader:
        conn = reader.connections[0]
        assert reader.message_count == 120 and conn.msgtype == "sensor_msgs/msg/JointState"
        assert conn.ext.offered_qos_profiles == [bags.make_qos(reliable=False, depth=7)]
        assert conn.digest.startswith("RIHS01_")
    info = bags.bag_info(bag)
    assert info["complete"] and info["problems"] == [] and info["custom_data"] == {"kind": "test"}
    again = reindex(bag)
    assert not again.changed and again.message_count == 120 and "already whole" in again.describe()


def test_a_file_cut_in_a_record_keeps_its_complete_chunks(tmp_path: Path) -> None:
    joints = [
        JointStateFrame(
            t=i * 1e-3, names=[f"j{k}" for k in range(7)], position=np.full(7, float(i)), velocity=np.full(7, -float(i))
        )
        for i in range(12000)
    ]
    bag = bags.write_result_bag(tmp_path / "big", actions=make_actions(), joint_states=joints, start_ns=START)
    truncate(bag / "big_0.mcap")
    with pytest.warns(bags.BagTruncatedWarning):
        recovered = len(bags.read_joint_states(bag))
    result = reindex(bag)
    assert result.changed and result.dropped_bytes > 0
    assert result.counts[bags.TOPIC_JOINT_STATES] == recovered
    with Reader(bag) as reader:
        assert {c.topic: c.msgcount for c in reader.connections}[bags.TOPIC_JOINT_STATES] == recovered
    assert bags.read_actions(bag) == make_actions()  # the project's own type, from the recorded schema
    assert bags.BagReader(bag).complete


def test_a_whole_mcap_without_metadata_gets_one(tmp_path: Path) -> None:
    bag = killed_bag(tmp_path / "nometa", written=30, flushed_at=29)
    (bag / "metadata.yaml").unlink()
    result = reindex(bag)
    assert result.message_count == 30 and (bag / "metadata.yaml").is_file()
    assert read_positions(bag) == [float(i) for i in range(30)]


def test_a_whole_bag_is_left_untouched(tmp_path: Path) -> None:
    bag = bags.write_demo_bag(tmp_path / "demo", make_actions(), start_ns=START)
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    result = reindex(bag)
    assert not result.changed and result.message_count == 1
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before


def test_what_cannot_be_reindexed_says_why(tmp_path: Path) -> None:
    with pytest.raises(BagNotFoundError, match="no such bag"):
        reindex(tmp_path / "absent")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="no .mcap file"):
        reindex(tmp_path / "empty")
    (tmp_path / "text").mkdir()
    (tmp_path / "text" / "text_0.mcap").write_text("not mcap at all")
    with pytest.raises(BagError, match="not an MCAP file"):
        reindex(tmp_path / "text")
    two = killed_bag(tmp_path / "two", written=3, flushed_at=2)
    (two / "two_1.mcap").write_bytes((two / "two_0.mcap").read_bytes())
    with pytest.raises(BagError, match="2 .mcap files"):
        reindex(two)
    assert not (two / ".reindex").exists()
