"""Tests of ros_difftransfer.views.playback: the player's schedule, QoS and the local execute, without DDS."""

from __future__ import annotations

import itertools
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from rosbags.interfaces import QosHistory
from rosbags.typesys import Stores, get_typestore

from ros_difftransfer import bags
from ros_difftransfer.bags import (
    TOPIC_ACTIONS,
    TOPIC_JOINT_STATES,
    BagError,
    BagNotFoundError,
    BagTruncatedWarning,
    RawBagWriter,
    make_qos,
)
from ros_difftransfer.views import playback
from ros_difftransfer.views.playback import MIN_LOOP_PERIOD_S, Playback, PlaybackError, PlaybackQos, schedule

START = 1_700_000_000_000_000_000
MS = 1_000_000
STORE = get_typestore(Stores.ROS2_JAZZY)
STRING = "std_msgs/msg/String"
FLOAT = "std_msgs/msg/Float64"
REPO = Path(__file__).resolve().parents[2]


def string_cdr(text: str) -> bytes:
    return bytes(STORE.serialize_cdr(STORE.types[STRING](data=text), STRING))


def float_cdr(x: float) -> bytes:
    return bytes(STORE.serialize_cdr(STORE.types[FLOAT](data=x), FLOAT))


#: (topic, offset ms, value): /a at 0, 100, 200 ms; /b at 50 and 300 ms (the bag spans 300 ms).
MESSAGES = [("/a", 0, "a0"), ("/b", 50, 1.5), ("/a", 100, "a1"), ("/a", 200, "a2"), ("/b", 300, 2.5)]


def encode(topic: str, value) -> bytes:
    return string_cdr(value) if topic == "/a" else float_cdr(value)


@pytest.fixture
def bag(tmp_path: Path) -> Path:
    path = tmp_path / "two_topics"
    with RawBagWriter(path, {"/a": STRING, "/b": FLOAT}, latched=["/a"]) as w:
        for topic, ms, value in MESSAGES:
            w.write(topic, START + ms * MS, encode(topic, value))
    return path


def delays(items) -> list[float]:
    return [round(i.delay_s, 9) for i in items]


# --------------------------------------------------------------------------- timing


@pytest.mark.parametrize("rate", [1.0, 2.0, 0.5])
def test_schedule_keeps_recorded_timing_divided_by_rate(bag: Path, rate: float) -> None:
    items = list(schedule(bag, rate=rate))
    assert [(i.topic, i.raw) for i in items] == [(t, encode(t, v)) for t, _, v in MESSAGES]
    assert delays(items) == [round(ms / 1000 / rate, 9) for _, ms, _ in MESSAGES]
    assert [i.msgtype for i in items] == [STRING, FLOAT, STRING, STRING, FLOAT]
    assert Playback(bag, rate).duration_s == pytest.approx(0.3 / rate)


def test_topic_filter_keeps_offsets_from_the_bag_start(bag: Path) -> None:
    items = list(schedule(bag, topics=["b"]))  # relative names are taken as absolute
    assert [i.topic for i in items] == ["/b", "/b"]
    assert delays(items) == [0.05, 0.3]
    assert [STORE.deserialize_cdr(i.raw, FLOAT).data for i in items] == [1.5, 2.5]
    pb = Playback(bag, topics=["/a", "/a"])
    assert list(pb.topics) == ["/a"] and pb.messages_per_pass == 3
    assert [i.topic for i in pb] == ["/a"] * 3


def test_loop_repeats_every_duration_over_rate(bag: Path) -> None:
    items = list(schedule(bag, rate=2.0, loop=True, max_loops=3))
    assert len(items) == 3 * len(MESSAGES)
    one = [ms / 1000 / 2.0 for _, ms, _ in MESSAGES]
    assert delays(items) == [round(k * 0.15 + d, 9) for k in range(3) for d in one]
    assert all(b >= a for a, b in itertools.pairwise(i.delay_s for i in items))
    # Without max_loops the schedule never ends.
    endless = list(itertools.islice(schedule(bag, loop=True), 4 * len(MESSAGES) + 1))
    assert endless[-1].delay_s == pytest.approx(4 * 0.3) and endless[-1].topic == "/a"
    # max_loops only counts with loop.
    assert len(list(schedule(bag, max_loops=3))) == len(MESSAGES)


def test_loop_of_a_bag_of_one_instant_is_throttled(tmp_path: Path) -> None:
    path = tmp_path / "instant"
    with RawBagWriter(path, {"/a": STRING}) as w:
        w.write("/a", START, string_cdr("x"))
        w.write("/a", START, string_cdr("y"))
    items = list(schedule(path, rate=100.0, loop=True, max_loops=3))
    assert delays(items) == [
        0.0,
        0.0,
        MIN_LOOP_PERIOD_S,
        MIN_LOOP_PERIOD_S,
        2 * MIN_LOOP_PERIOD_S,
        2 * MIN_LOOP_PERIOD_S,
    ]


def test_demo_bag_schedule_and_qos() -> None:
    path = REPO / "bags" / "close_grill_source"
    pb = Playback(path, rate=2.0)
    assert pb.topics[TOPIC_ACTIONS].qos == PlaybackQos(reliable=True, transient_local=True, depth=1)
    assert pb.topics[TOPIC_JOINT_STATES].qos == PlaybackQos(reliable=True, transient_local=False, depth=10)
    items = list(pb)
    frames = bags.read_joint_states(path)
    assert len(items) == 1 + len(frames) == pb.messages_per_pass
    js = [i for i in items if i.topic == TOPIC_JOINT_STATES]
    assert [i.delay_s for i in js] == pytest.approx([f.t / 2.0 for f in frames], abs=1e-9)
    last = bags.decode_record(js[-1].msgtype, js[-1].raw)  # the raw CDR is the recorded message
    assert last.names == frames[-1].names and np.array_equal(last.position, frames[-1].position)
    assert np.array_equal(last.velocity, frames[-1].velocity, equal_nan=True)


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize("rate", [0, -1.0, math.nan, math.inf, "fast", None])
def test_bad_rate_is_refused(bag: Path, rate) -> None:
    with pytest.raises(PlaybackError, match="rate must be"):
        schedule(bag, rate=rate)
    with pytest.raises(ValueError):  # a user error for the CLI
        Playback(bag, rate=rate)


def test_unknown_or_empty_topic_selection_is_refused(bag: Path) -> None:
    with pytest.raises(PlaybackError, match=r"no topic /nope, /c in this bag \(its topics: /a, /b\)"):
        schedule(bag, topics=["/a", "/nope", "c"])
    with pytest.raises(PlaybackError, match="no topics selected"):
        schedule(bag, topics=[])
    with pytest.raises(PlaybackError, match="bad topic name"):
        schedule(bag, topics=["/"])
    for bad in (0, -2, 1.5, True):
        with pytest.raises(PlaybackError, match="max_loops"):
            schedule(bag, loop=True, max_loops=bad)


def test_empty_bags_are_refused(tmp_path: Path) -> None:
    empty = tmp_path / "empty"
    RawBagWriter(empty, {"/a": STRING}).open().close()
    with pytest.raises(PlaybackError, match="holds no messages"):
        schedule(empty)
    silent = tmp_path / "silent_topic"
    with RawBagWriter(silent, {"/a": STRING, "/b": FLOAT}) as w:
        w.write("/a", START, string_cdr("x"))
    with pytest.raises(PlaybackError, match="no messages on /b"):
        schedule(silent, topics=["/b"])
    assert [i.topic for i in schedule(silent)] == ["/a"]
    with pytest.raises(BagNotFoundError):
        schedule(tmp_path / "missing")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match="not an MCAP file"):
        schedule(junk)


def test_truncated_bag_plays_up_to_its_last_complete_chunk(tmp_path: Path) -> None:
    # 24 messages of ~100 kB: several 1 MiB chunks, so the cut leaves whole chunks before it.
    path = tmp_path / "big"
    payloads = [string_cdr(f"{i:04d}" + "x" * 100_000) for i in range(24)]
    with RawBagWriter(path, {"/a": STRING}) as w:
        for i, raw in enumerate(payloads):
            w.write("/a", START + i * 10 * MS, raw)
    full = list(schedule(path))
    mcap = path / "big_0.mcap"
    data = mcap.read_bytes()
    mcap.write_bytes(data[: int(len(data) * 0.6)])
    with pytest.warns(BagTruncatedWarning, match="truncated"):
        cut = list(schedule(path, rate=2.0))
    assert 0 < len(cut) < len(full)
    assert [i.raw for i in cut] == payloads[: len(cut)]
    assert delays(cut) == [round(k * 0.005, 9) for k in range(len(cut))]
    # Cut inside the first chunk: nothing complete, a clear error instead of a crash.
    mcap.write_bytes(data[:5000])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BagTruncatedWarning)
        with pytest.raises(BagError, match="no messages|truncated"):
            schedule(path)


# --------------------------------------------------------------------------- QoS


def test_playback_qos_follows_the_recorded_offers() -> None:
    reliable, latched = make_qos(), make_qos(transient_local=True, depth=1)
    best_effort = make_qos(reliable=False, depth=5)
    assert playback.playback_qos([]) == PlaybackQos(True, False, 10)
    assert playback.playback_qos([latched]) == PlaybackQos(True, True, 1)
    assert playback.playback_qos([latched, reliable]) == PlaybackQos(True, False, 10)  # not every one latched
    assert playback.playback_qos([reliable, best_effort]) == PlaybackQos(False, False, 10)
    # As `ros2 bag record` stores graph QoS: history unknown, depth 0 -> the default depth.
    graph = make_qos()._replace(depth=0, history=QosHistory.UNKNOWN)  # a NamedTuple
    assert playback.playback_qos([graph]).depth == playback.DEFAULT_DEPTH
    assert PlaybackQos(True, True, 1).publisher_depth == 1
    assert PlaybackQos(True, False, 10).publisher_depth >= 1000


# --------------------------------------------------------------------------- execute (no ROS)


def test_execute_bag_replays_the_actions_in_c_mujoco(tmp_path: Path) -> None:
    from ros_difftransfer.engine.replay import replay
    from ros_difftransfer.tasks import get_task

    path = REPO / "bags" / "close_grill_source"
    rec = bags.read_actions(path)
    task = get_task(rec.task)
    rep = replay(task, rec.actuator_targets, rec.delta, rec.initial_qpos, rec.initial_qvel)
    out = playback.execute_bag(path)
    assert out["task"] == "close_grill" and out["steps"] == task.steps
    assert out["distance"] == rep.distance and out["success"] is True and rep.success
    assert out["distance_unit"] == "deg" and out["scene_matches"] is True
    assert out["recorded_distance"] is None  # a demo bag has no summary
    # A result bag reports the recorded d next to the replayed one; a changed action changes d.
    moved = bags.ActionRecord(**{**rec.__dict__, "actuator_targets": rec.actuator_targets * 0.5})
    summary = bags.SummaryRecord(
        task=task.name,
        method="direct",
        seed=0,
        delta_target=np.zeros(6),
        success=False,
        iterations=0,
        subtasks=0,
        rejected=0,
        rollouts=1,
        distance=12.5,
        distance_mjx=12.0,
        distance_unit="deg",
        wall_s=0.0,
        reason="budget exhausted",
        params_yaml="",
    )
    result = bags.write_result_bag(tmp_path / "result", actions=moved, source=rec, summary=summary)
    out2 = playback.execute_bag(result)  # the final actions (not the source) are replayed
    assert out2["recorded_distance"] == 12.5 and out2["distance"] != out["distance"]
    with pytest.raises(BagError, match="no message on /difftransfer/actions"):
        playback.execute_bag(_bag_without_actions(tmp_path))


def _bag_without_actions(tmp_path: Path) -> Path:
    path = tmp_path / "no_actions"
    with RawBagWriter(path, {"/a": STRING}) as w:
        w.write("/a", START, string_cdr("x"))
    return path
