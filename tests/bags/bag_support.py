"""Shared by the bag tests: small records of every kind, and helpers to compare and damage bags."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from ros_difftransfer.bags import ActionRecord, HopRecord, JointStateFrame, SummaryRecord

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
        HopRecord(
            hop_index=i,
            delta=np.arange(6) * 0.1 * (i + 1),
            iterations=10 + i,
            loss=0.5 / (i + 1),
            distance=2.0 - i,
            accepted=i != 1,
            q_value=-1.25 * i,
        )
        for i in range(n)
    ]


def make_summary() -> SummaryRecord:
    return SummaryRecord(
        task="push-0",
        method="diff_transfer",
        seed=-3,
        delta_target=np.array([0.1, 0, 0, 0, 0, 0.5]),
        success=True,
        iterations=123,
        subtasks=2,
        rejected=1,
        rollouts=456,
        distance=1.5,
        distance_mjx=1.25,
        distance_unit="deg",
        wall_s=12.25,
        reason="reached target",
        params_yaml="lr: 0.01\nhops: 4\n",
        limit_names=["position", "velocity", "acceleration", "jerk"],
        limit_ratios=np.array([0.5, 0.75, 1.0, 0.125]),
    )


def make_joints(n: int = 4, dt: float = 0.01) -> list[JointStateFrame]:
    rng = np.random.default_rng(7)
    return [
        JointStateFrame(t=i * dt, names=list(JOINTS), position=rng.normal(size=3), velocity=rng.normal(size=3))
        for i in range(n)
    ]


def assert_frames_equal(got: list[JointStateFrame], want: list[JointStateFrame]) -> None:
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        assert g.t == pytest.approx(w.t, abs=1e-9)  # stamps have 1 ns resolution
        assert g.names == w.names
        np.testing.assert_array_equal(g.position, w.position)
        np.testing.assert_array_equal(g.velocity, w.velocity)


def truncate(path: Path, fraction: float = 0.5) -> None:
    """Cut a file to ``fraction`` of its size, as a killed writer leaves it."""
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])


def write_foreign_bag(path: Path) -> tuple[list[int], list[bytes]]:
    """A bag written by rosbags alone: five JointStates on /robot/joint_states, 50 ms apart;
    returns their stamps and CDR bytes."""
    store = get_typestore(Stores.ROS2_JAZZY)
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    stamps = [START + i * 50_000_000 for i in range(5)]
    raws = []
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/robot/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        for i, ts in enumerate(stamps):
            msg = JointState(
                header=Header(stamp=Time(sec=ts // 10**9, nanosec=ts % 10**9), frame_id="base"),
                name=["a", "b"],
                position=np.array([i, -i], dtype=float),
                velocity=np.zeros(0),
                effort=np.zeros(0),
            )
            raw = bytes(store.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
            raws.append(raw)
            writer.write(conn, ts, raw)
    return stamps, raws
