"""The bag player and recorder over real DDS, each in its own process.

- a bag written by ``rosbags`` (standard types) plays back through the player process; this
  process receives the messages with their recorded values, in order, at the recorded timing
  over the rate, looped, filtered by topic, the latched topic republished transient_local;
- the recorder process records this process's publishers (a standard type, the project's
  custom ActionSequence latched before the recorder started, a best-effort topic) into a bag
  that ``rosbags`` reads back (its own reader and type definitions from the bag) with the same
  counts and values; SIGINT/SIGTERM close the bag; an existing bag is refused; a recorder
  killed with SIGKILL mid-stream loses at most about its flush period, and after
  ``bag reindex`` rosbags reads back what it had received;
- ``--execute`` sends the demo bag's actions to a sim node and reports the d of ``verify.replay``.

Everything runs in a DDS domain of this module's own (ros_support.DOMAIN_ID + 2), with
localhost-only discovery, so it neither sees nor disturbs the session's node set.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from ros_support import DOMAIN_ID, REPO, SKIP_REASON, TASK, RosClient, write_params

pytestmark = pytest.mark.ros
if SKIP_REASON:
    pytest.skip(SKIP_REASON, allow_module_level=True)

from rclpy.duration import Duration  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime  # noqa: E402
from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

BAG_DOMAIN_ID = DOMAIN_ID + 2  # <= 100; DOMAIN_ID: the session's nodes, DOMAIN_ID + 1: test_up
ENV = {**os.environ, "ROS_DOMAIN_ID": str(BAG_DOMAIN_ID), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
DEMO_BAG = REPO / "bags" / f"{TASK}_source"
START = 1_700_000_000_000_000_000
#: The rosbags-written bag: N_JS joint states every JS_DT_MS (span 1.16 s), one latched string.
N_JS, JS_DT_MS = 30, 40
INF = QosTime(9223372036, 854775807)


def qos(reliable: bool = True, latched: bool = False, depth: int = 10) -> Qos:
    return Qos(
        QosHistory.KEEP_LAST,
        depth,
        QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
        INF,
        INF,
        QosLiveliness.AUTOMATIC,
        INF,
        False,
    )


@pytest.fixture(scope="module")
def ros() -> RosClient:
    client = RosClient(domain_id=BAG_DOMAIN_ID)
    yield client
    client.close()


def run_module(module: str, *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", module, *args], env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def finish(proc: subprocess.Popen, timeout: float) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        raise AssertionError(f"{proc.args} did not finish within {timeout} s; stderr:\n{err}") from None
    return proc.returncode, out, err


# --------------------------------------------------------------------------- player


def rosbags_bag(path: Path) -> dict:
    """A bag written by rosbags alone (no project code): JointState, a latched String, a Float64."""
    store = get_typestore(Stores.ROS2_JAZZY)
    T = store.types
    expected = {"js": [], "latched": "robot description v1"}
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        js = w.add_connection(
            "/joint_states", "sensor_msgs/msg/JointState", typestore=store, offered_qos_profiles=[qos()]
        )
        latched = w.add_connection(
            "/description", "std_msgs/msg/String", typestore=store, offered_qos_profiles=[qos(latched=True, depth=1)]
        )
        other = w.add_connection("/other", "std_msgs/msg/Float64", typestore=store, offered_qos_profiles=[qos()])
        w.write(
            latched,
            START,
            bytes(store.serialize_cdr(T["std_msgs/msg/String"](data=expected["latched"]), "std_msgs/msg/String")),
        )
        for i in range(N_JS):
            ts = START + i * JS_DT_MS * 1_000_000
            pos = np.array([0.1 * i, -0.2 * i, np.pi], dtype=float)
            msg = T["sensor_msgs/msg/JointState"](
                header=T["std_msgs/msg/Header"](
                    stamp=T["builtin_interfaces/msg/Time"](sec=ts // 10**9, nanosec=ts % 10**9), frame_id="base"
                ),
                name=["a", "b", "c"],
                position=pos,
                velocity=np.zeros(0),
                effort=np.zeros(0),
            )
            w.write(js, ts, bytes(store.serialize_cdr(msg, "sensor_msgs/msg/JointState")))
            expected["js"].append((ts, pos))
            if i % 10 == 0:
                w.write(
                    other,
                    ts,
                    bytes(store.serialize_cdr(T["std_msgs/msg/Float64"](data=float(i)), "std_msgs/msg/Float64")),
                )
    return expected


def test_player_republishes_a_rosbags_bag_with_its_timing(ros: RosClient, tmp_path: Path) -> None:
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, String

    bag = tmp_path / "foreign"
    expected = rosbags_bag(bag)
    lock = threading.Lock()
    got: dict[str, list] = {"js": [], "latched": [], "other": []}

    def keep(key):
        def callback(msg, info):
            with lock:
                got[key].append((msg, info["received_timestamp"]))

        return callback

    subs = [
        ros.node.create_subscription(JointState, "/joint_states", keep("js"), 500),
        ros.node.create_subscription(
            String, "/description", keep("latched"), QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        ),
        ros.node.create_subscription(Float64, "/other", keep("other"), 10),
    ]
    rate = 2.0
    proc = run_module(
        "ros_difftransfer.nodes.player_node",
        str(bag),
        "--rate",
        str(rate),
        "--loop",
        "--max-loops",
        "2",
        "--topics",
        "/joint_states",
        "description",
        "--wait-subscribers",
        "1",
        "--timeout",
        "60",
        "--json",
    )
    offered = {}
    others = 0
    while proc.poll() is None:  # the player's publishers as the graph shows them, while it plays
        for info in ros.node.get_publishers_info_by_topic("/description"):
            offered[info.node_name] = info.qos_profile
        others = max(others, ros.node.count_publishers("/other"))
        time.sleep(0.05)
    code, out, err = finish(proc, 60)
    assert code == 0, err
    result = json.loads(out.strip().splitlines()[-1])
    assert result["published"] == 2 * (N_JS + 1) and result["loops"] == 2 and not result["interrupted"]
    assert result["topics"]["/description"] == {
        "type": "std_msgs/msg/String",
        "published": 2,
        "reliable": True,
        "transient_local": True,
        "as": "/description",
    }
    ros.wait_for(lambda: len(got["js"]) >= 2 * N_JS and len(got["latched"]) >= 2, 10.0, "every message")
    for s in subs:
        ros.node.destroy_subscription(s)

    # Count, order and values: the recorded CDR, header stamps included, twice (loop).
    msgs = [m for m, _ in got["js"]]
    assert len(msgs) == 2 * N_JS
    for m, (ts, pos) in zip(msgs, expected["js"] * 2, strict=True):
        assert list(m.name) == ["a", "b", "c"] and m.header.frame_id == "base"
        assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == ts
        assert np.array_equal(np.array(m.position), pos)
    assert [m.data for m, _ in got["latched"]] == [expected["latched"]] * 2
    # The topic filter: /other was neither published nor received.
    assert got["other"] == [] and others == 0
    # The latched topic is offered transient_local by the player, as recorded.
    assert offered.get("difftransfer_player") is not None
    assert offered["difftransfer_player"].durability == DurabilityPolicy.TRANSIENT_LOCAL
    # Timing: one pass spans the recorded 1.16 s over the rate (0.58 s), the next starts after it.
    stamps = [t for _, t in got["js"]]
    first, second = stamps[:N_JS], stamps[N_JS:]
    span = (N_JS - 1) * JS_DT_MS / 1000 / rate
    assert (first[-1] - first[0]) / 1e9 == pytest.approx(span, abs=0.15)
    assert (second[0] - first[0]) / 1e9 == pytest.approx(span, abs=0.15)
    gaps = np.diff(first) / 1e9
    assert np.median(gaps) == pytest.approx(JS_DT_MS / 1000 / rate, abs=0.01)


def test_player_reports_bad_arguments(tmp_path: Path) -> None:
    bag = tmp_path / "foreign"
    rosbags_bag(bag)
    for args, fragment in (
        (["--rate", "0"], "rate must be"),
        (["--topics", "/nope"], "no topic /nope"),
        (["--execute"], "no message on /difftransfer/actions"),
    ):
        code, _, err = finish(run_module("ros_difftransfer.nodes.player_node", str(bag), *args), 60)
        assert code == 2 and fragment in err and "Traceback" not in err, (args, err)


# --------------------------------------------------------------------------- recorder


def test_recorder_records_what_rosbags_reads_back(ros: RosClient, tmp_path: Path) -> None:
    from difftransfer_interfaces.msg import ActionSequence
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from ros_difftransfer.bags import bag_info
    from ros_difftransfer.engine.demos import load_source
    from ros_difftransfer.nodes.messages import record_to_msg
    from ros_difftransfer.tasks import get_task

    source = load_source(get_task(TASK))
    node = ros.node
    latched = node.create_publisher(
        ActionSequence, "/rec/actions", QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    )
    latched.publish(record_to_msg(source))  # before the recorder exists: it must take the history
    states = node.create_publisher(JointState, "/rec/joint_states", 100)
    fast = node.create_publisher(
        Float64, "/rec/best_effort", QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    )
    out = tmp_path / "recorded"
    proc = run_module(
        "ros_difftransfer.nodes.recorder_node",
        "/rec/joint_states",
        "rec/actions",
        "/rec/best_effort",
        "/rec/never",
        "-o",
        str(out),
        "--ros-args",
        "-p",
        "poll_period_s:=0.2",
    )
    try:
        ros.wait_for(
            lambda: proc.poll() is not None or all(p.get_subscription_count() >= 1 for p in (latched, states, fast)),
            60.0,
            "the recorder subscribed to every published topic",
        )
        assert proc.poll() is None, finish(proc, 5)
        n = 25
        for i in range(n):
            states.publish(JointState(name=["x", "y"], position=[float(i), 2.0 * i]))
        for i in range(5):
            fast.publish(Float64(data=0.5 * i))
            time.sleep(0.02)
        assert states.wait_for_all_acked(Duration(seconds=10)) and latched.wait_for_all_acked(Duration(seconds=10))
        time.sleep(0.3)  # best effort has no acknowledgements
        proc.send_signal(signal.SIGINT)
        code, _, err = finish(proc, 30)
    finally:
        if proc.poll() is None:
            proc.kill()
        for p in (latched, states, fast):
            node.destroy_publisher(p)
    assert code == 0, err
    assert f"closed {out}" in err and "never published: /rec/never" in err

    # rosbags, on its own: counts, types, decoded values (types from the bag's own schemas).
    with AnyReader([out]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts["/rec/joint_states"] == n and counts["/rec/actions"] == 1
        assert 1 <= counts["/rec/best_effort"] <= 5 and "/rec/never" not in counts
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types["/rec/actions"] == "difftransfer_interfaces/msg/ActionSequence"
        decoded: dict[str, list] = {}
        for conn, _ts, raw in reader.messages():
            decoded.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    assert [list(m.position) for m in decoded["/rec/joint_states"]] == [[float(i), 2.0 * i] for i in range(n)]
    assert all(list(m.name) == ["x", "y"] for m in decoded["/rec/joint_states"])
    seq = decoded["/rec/actions"][0]
    assert seq.task == TASK and list(seq.joint_names) == source.joint_names and seq.steps == source.steps
    assert np.array_equal(np.asarray(seq.actuator_targets).reshape(source.steps, -1), source.actuator_targets)
    assert np.array_equal(seq.delta, source.delta) and seq.scene_sha256 == source.scene_sha256
    assert {m.data for m in decoded["/rec/best_effort"]} <= {0.5 * i for i in range(5)}
    # The publishers' QoS went into the bag as rosbag2 records it (rosbags' plain reader agrees).
    with Reader(out) as reader:
        offered = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
        assert reader.message_count == sum(counts.values())
    assert offered["/rec/actions"][0].durability == QosDurability.TRANSIENT_LOCAL
    assert offered["/rec/joint_states"][0].durability == QosDurability.VOLATILE
    assert offered["/rec/best_effort"][0].reliability == QosReliability.BEST_EFFORT
    info = bag_info(out)
    assert info["complete"] and info["problems"] == [] and info["version"] == 9
    assert (out / "recorded_0.mcap").is_file()


def test_recorder_closes_on_sigterm_and_refuses_an_existing_bag(ros: RosClient, tmp_path: Path) -> None:
    from std_msgs.msg import String

    from ros_difftransfer.bags import bag_info

    pub = ros.node.create_publisher(
        String, "/rec/status", QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    )
    pub.publish(String(data="ready"))
    out = tmp_path / "status"
    try:
        proc = run_module("ros_difftransfer.nodes.recorder_node", "/rec/status", "-o", str(out))
        ros.wait_for(
            lambda: proc.poll() is not None or pub.get_subscription_count() >= 1, 60.0, "the recorder subscribed"
        )
        assert pub.wait_for_all_acked(Duration(seconds=10))
        proc.send_signal(signal.SIGTERM)
        code, _, err = finish(proc, 30)
        assert code == 0, err
        info = bag_info(out)
        assert info["complete"] and info["message_count"] == 1, info
        before = {p.name: p.read_bytes() for p in out.iterdir()}
        # A second recorder on the same path: refused at start, the bag untouched.
        code, _, err = finish(run_module("ros_difftransfer.nodes.recorder_node", "/rec/status", "-o", str(out)), 60)
        assert code == 1 and "already exists" in err and "refusing to overwrite" in err, err
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    finally:
        ros.node.destroy_publisher(pub)


#: Messages a killed recorder must keep: of those published up to this long before the kill ...
KILL_HORIZON_S = 1.0
#: ... at least this share is read back after `bag reindex` (the issue's bar).
KILL_KEPT = 0.95


def test_a_recorder_killed_mid_stream_keeps_what_it_had_a_second_before(ros: RosClient, tmp_path: Path) -> None:
    """SIGKILL while JointStates stream at 100 Hz: metadata.yaml is there from the start, and after
    `difftransfer bag reindex` rosbags reads back >= 95% of what was published up to 1 s before the kill."""
    from sensor_msgs.msg import JointState

    from ros_difftransfer.bags import reindex

    pub = ros.node.create_publisher(JointState, "/crash/joint_states", 100)
    out = tmp_path / "killed"
    proc = run_module(
        "ros_difftransfer.nodes.recorder_node",
        "/crash/joint_states",
        "-o",
        str(out),
        "--ros-args",
        "-p",
        "poll_period_s:=0.2",
    )
    sent: list[float] = []  # time.monotonic() of message i
    try:
        ros.wait_for(
            lambda: proc.poll() is not None or pub.get_subscription_count() >= 1, 60.0, "the recorder subscribed"
        )
        assert proc.poll() is None, finish(proc, 5)
        assert (out / "metadata.yaml").is_file()  # written when the recorder started
        t_end = time.monotonic() + 3.0
        while time.monotonic() < t_end:
            pub.publish(JointState(name=["j"], position=[float(len(sent))]))
            sent.append(time.monotonic())
            time.sleep(0.01)
        killed = time.monotonic()
        proc.send_signal(signal.SIGKILL)
        for _ in range(20):  # the stream goes on past the kill
            pub.publish(JointState(name=["j"], position=[float(len(sent))]))
            sent.append(time.monotonic())
            time.sleep(0.01)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        ros.node.destroy_publisher(pub)
    with pytest.raises(ReaderError):  # rosbags cannot read an MCAP without its footer
        with Reader(out) as reader:
            list(reader.messages())
    result = reindex(out)
    assert result.changed and result.backup is not None and result.backup.is_file()
    with AnyReader([out]) as reader:
        got = {int(reader.deserialize(raw, conn.msgtype).position[0]) for conn, _, raw in reader.messages()}
    before = [i for i, t in enumerate(sent) if t <= killed - KILL_HORIZON_S]
    kept = sum(1 for i in before if i in got) / len(before)
    newest = max(got)
    print(
        f"recorder SIGKILLed after {sum(1 for t in sent if t <= killed)} messages: {len(got)} read back after "
        f"reindex; {100 * kept:.1f}% of the {len(before)} published up to {KILL_HORIZON_S:g} s before the kill; "
        f"the newest one read back was published {killed - sent[newest]:.2f} s before the kill"
    )
    assert kept >= KILL_KEPT
    assert all(sent[i] <= killed + 0.05 for i in got)  # nothing after the kill (0.05 s: in flight)


# --------------------------------------------------------------------------- execute


def test_execute_without_a_sim_node_is_a_clear_timeout() -> None:
    from ros_difftransfer.nodes.peers import PeerTimeout
    from ros_difftransfer.nodes.player_node import play

    t0 = time.monotonic()
    with pytest.raises(
        PeerTimeout,
        match=r"service /difftransfer_sim_absent/rollout is not available after 1 s: "
        r"is the sim node running \(ROS_DOMAIN_ID=",
    ):
        play(DEMO_BAG, execute=True, peer_wait=1.0, sim="/difftransfer_sim_absent", domain_id=BAG_DOMAIN_ID)
    assert time.monotonic() - t0 < 15.0


@pytest.fixture(scope="module")
def sim_node(ros: RosClient, tmp_path_factory: pytest.TempPathFactory):
    """One sim node for the module (close_grill, compiled lazily by the first rollout)."""
    from difftransfer_interfaces.srv import Rollout

    from ros_difftransfer.nodes.supervisor import start

    base = tmp_path_factory.mktemp("bag_sim")
    params = write_params(base / "params.yaml", sim={"tasks": [TASK], "warmup": False})
    group = start(
        ["sim"],
        params_file=params,
        env={"ROS_DOMAIN_ID": str(BAG_DOMAIN_ID)},
        log_dir=base / "logs",
        ready_timeout=None,
    )
    try:  # the supervisor's own wait looks in this process's domain: wait here, in the module's
        client = ros.node.create_client(Rollout, "/difftransfer_sim/rollout")
        deadline = time.monotonic() + 300.0
        while not client.wait_for_service(timeout_sec=1.0):
            assert not group.exited(), group.log_tail("sim")
            assert time.monotonic() < deadline, "the sim node's rollout service did not appear in 300 s"
        ros.node.destroy_client(client)
    except BaseException:
        group.stop()
        raise
    yield group
    codes = group.stop()
    assert codes == {"sim": 0}, group.log_tail("sim")


def test_execute_round_trip_reports_the_c_engine_d(ros: RosClient, sim_node) -> None:
    """d through the sim node equals verify.replay here: the same C engine, the same float64 inputs
    (CDR carries them bit for bit), so the tolerance is 1e-9 of the task unit (deg), not 1e-6."""
    from sensor_msgs.msg import JointState

    from ros_difftransfer.bags import read_actions
    from ros_difftransfer.engine.replay import replay
    from ros_difftransfer.tasks import ROBOT_JOINTS, get_task

    task = get_task(TASK)
    rec = read_actions(DEMO_BAG)
    seen: list = []
    sub = ros.node.create_subscription(JointState, "/joint_states", seen.append, 1000)
    try:
        proc = run_module(
            "ros_difftransfer.nodes.player_node",
            str(DEMO_BAG),
            "--execute",
            "--json",
            "--timeout",
            "600",
            "--peer-wait",
            "60",
        )
        code, out, err = finish(proc, 700)
        assert code == 0, err
        result = json.loads(out.strip().splitlines()[-1])
        rep = replay(task, rec.actuator_targets, rec.delta, rec.initial_qpos, rec.initial_qvel)
        assert result["mode"] == "execute" and result["task"] == TASK and result["joint_states"] == task.steps
        assert abs(result["distance"] - rep.distance) <= 1e-9, (result, rep.distance)
        assert result["success"] is rep.success is True and result["distance_unit"] == "deg"
        assert result["final_object_joint"] == pytest.approx(rep.object_joint[-1], abs=1e-12)
        assert result["success_mjx"] is True and np.isfinite(result["distance_mjx"])
        # The replay was published for everyone on /joint_states (here: a third process).
        ros.wait_for(lambda: len(seen) >= task.steps, 10.0, "the replay's joint states")
        assert list(seen[-1].name) == [*ROBOT_JOINTS, task.object_joint]
        assert seen[-1].position[-1] == rep.object_joint[-1]
    finally:
        ros.node.destroy_subscription(sub)
