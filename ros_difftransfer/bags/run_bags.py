"""The bags of a transfer run and of a source demonstration: every topic a result or a
demonstration records, written through :class:`~.writer.RawBagWriter`."""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from ros_difftransfer.bags import records
from ros_difftransfer.bags.cdr import encode_markers, encode_record, encode_tf, encode_transfer_path
from ros_difftransfer.bags.records import (
    ActionRecord,
    HopRecord,
    JointStateFrame,
    SceneFrame,
    SceneShape,
    SummaryRecord,
    TrajectoryRecord,
    as_f64,
)
from ros_difftransfer.bags.writer import RawBagWriter, refuse_existing

#: The topics a reader joining later still gets (transient local).
LATCHED_TOPICS = (
    records.TOPIC_SOURCE_ACTIONS,
    records.TOPIC_ACTIONS,
    records.TOPIC_PATH,
    records.TOPIC_SUMMARY,
    records.TOPIC_JOINT_TRAJECTORY,
)


def _write_bag(
    path: Path, topics: dict[str, str], messages: list[tuple[str, int, bytes]], custom: dict[str, str]
) -> Path:
    """Write pre-encoded messages; on failure remove the directory this call created."""
    refuse_existing(path)
    writer = RawBagWriter(path, topics, latched=LATCHED_TOPICS, custom_data=custom)
    try:
        writer.open()
        for topic, ts, raw in messages:
            writer.write(topic, ts, raw)
        writer.close()
    except BaseException:
        if writer._writer is not None:
            writer._writer.abort()
        shutil.rmtree(path, ignore_errors=True)  # we created it: the pre-check refused existing paths
        raise
    return path


def _start(start_ns: int | None) -> int:
    start = time.time_ns() if start_ns is None else int(start_ns)
    if start < 0:
        raise ValueError(f"start_ns must be >= 0, got {start}")
    return start


def _joint_messages(frames: Iterable[JointStateFrame], start: int) -> list[tuple[str, int, bytes]]:
    out = []
    for frame in frames:
        if not isinstance(frame, JointStateFrame):
            raise TypeError(f"joint_states must hold JointStateFrame, got {type(frame).__name__}")
        ts = start + round(frame.t * 1e9)
        out.append((records.TOPIC_JOINT_STATES, ts, encode_record(frame, ts)[1]))
    return out


def _scene_messages(
    shapes: Sequence[SceneShape], frames: Sequence[SceneFrame], start: int
) -> list[tuple[str, int, bytes]]:
    """Per scene frame, its TFMessage on TOPIC_TF and (with shapes) a MarkerArray of every shape."""
    for shape in shapes:
        if not isinstance(shape, SceneShape):
            raise TypeError(f"scene_shapes must hold SceneShape, got {type(shape).__name__}")
    out = []
    for frame in frames:
        if not isinstance(frame, SceneFrame):
            raise TypeError(f"scene_frames must hold SceneFrame, got {type(frame).__name__}")
        ts = start + round(frame.t * 1e9)
        out.append((records.TOPIC_TF, ts, encode_tf(frame, ts)))
        if shapes:
            out.append((records.TOPIC_SCENE_MARKERS, ts, encode_markers(shapes, ts)))
    return out


def write_result_bag(
    path: str | os.PathLike[str],
    *,
    actions: ActionRecord,
    source: ActionRecord | None = None,
    hops: Sequence[HopRecord] = (),
    summary: SummaryRecord | None = None,
    joint_states: Sequence[JointStateFrame] = (),
    method: str = "",
    delta_target: Any = None,
    start_ns: int | None = None,
    scene_shapes: Sequence[SceneShape] = (),
    scene_frames: Sequence[SceneFrame] = (),
    robot_joint_names: Sequence[str] | None = None,
    trajectory: TrajectoryRecord | None = None,
) -> Path:
    """Write the bag of one transfer run; returns its directory.

    Topics: TOPIC_ACTIONS (final actions), TOPIC_JOINT_TRAJECTORY (the final actions as one
    trajectory_msgs/JointTrajectory: ``trajectory``, default their positions alone under
    ``robot_joint_names``, default the model's names),
    TOPIC_SOURCE_ACTIONS (if ``source``),
    TOPIC_PATH (one TransferPath with all hops), TOPIC_PROGRESS (one PathHop per
    hop), TOPIC_SUMMARY (if ``summary``), TOPIC_JOINT_STATES at start + t; with
    ``scene_frames``, for each frame a tf2_msgs/TFMessage on TOPIC_TF and (with
    ``scene_shapes``) a visualization_msgs/MarkerArray of the shapes on
    TOPIC_SCENE_MARKERS, at start + t, which Foxglove and RViz draw as they are. All
    but the joint states and scene frames are stamped at ``start_ns`` (default: now).
    ``delta_target`` defaults to the summary's, else to ``actions.delta``.
    Refuses to overwrite an existing path (FileExistsError).
    """
    path = Path(path)
    refuse_existing(path)
    if not isinstance(actions, ActionRecord):
        raise TypeError(f"actions must be an ActionRecord, got {type(actions).__name__}")
    if source is not None and not isinstance(source, ActionRecord):
        raise TypeError(f"source must be an ActionRecord or None, got {type(source).__name__}")
    if summary is not None and not isinstance(summary, SummaryRecord):
        raise TypeError(f"summary must be a SummaryRecord or None, got {type(summary).__name__}")
    hops = list(hops)
    for hop in hops:
        if not isinstance(hop, HopRecord):
            raise TypeError(f"hops must hold HopRecord, got {type(hop).__name__}")
    if delta_target is None:
        delta_target = summary.delta_target if summary is not None else actions.delta
    target = as_f64(delta_target, "delta_target", (None,))
    start = _start(start_ns)

    topics: dict[str, str] = {}
    msgs: list[tuple[str, int, bytes]] = []

    def add(topic: str, msgtype: str, raw: bytes, ts: int = start) -> None:
        topics.setdefault(topic, msgtype)
        msgs.append((topic, ts, raw))

    if source is not None:
        add(records.TOPIC_SOURCE_ACTIONS, records.TYPE_ACTION_SEQUENCE, encode_record(source, start)[1])
    add(records.TOPIC_ACTIONS, records.TYPE_ACTION_SEQUENCE, encode_record(actions, start)[1])
    if trajectory is None:
        trajectory = TrajectoryRecord.of_actions(actions, list(robot_joint_names or ()))
    add(records.TOPIC_JOINT_TRAJECTORY, records.TYPE_JOINT_TRAJECTORY, encode_record(trajectory, start)[1])
    add(
        records.TOPIC_PATH,
        records.TYPE_TRANSFER_PATH,
        encode_transfer_path(actions.task, str(method), target, hops, start),
    )
    for hop in hops:
        add(records.TOPIC_PROGRESS, records.TYPE_PATH_HOP, encode_record(hop, start)[1])
    if summary is not None:
        add(records.TOPIC_SUMMARY, records.TYPE_TRANSFER_SUMMARY, encode_record(summary, start)[1])
    joint = _joint_messages(joint_states, start)
    if joint:
        topics[records.TOPIC_JOINT_STATES] = records.TYPE_JOINT_STATE
        msgs.extend(joint)
    scene = _scene_messages(scene_shapes, scene_frames, start)
    if scene:
        topics[records.TOPIC_TF] = records.TYPE_TF_MESSAGE
        if scene_shapes:
            topics[records.TOPIC_SCENE_MARKERS] = records.TYPE_MARKER_ARRAY
        msgs.extend(scene)
    custom = {
        "ros_difftransfer.kind": "result",
        "ros_difftransfer.task": actions.task,
        "ros_difftransfer.method": str(method),
    }
    return _write_bag(path, topics, msgs, custom)


def write_demo_bag(
    path: str | os.PathLike[str],
    actions: ActionRecord,
    joint_states: Sequence[JointStateFrame] = (),
    *,
    start_ns: int | None = None,
) -> Path:
    """Write a source-demonstration bag: TOPIC_ACTIONS (at start) plus joint states."""
    path = Path(path)
    refuse_existing(path)
    if not isinstance(actions, ActionRecord):
        raise TypeError(f"actions must be an ActionRecord, got {type(actions).__name__}")
    start = _start(start_ns)
    topics = {records.TOPIC_ACTIONS: records.TYPE_ACTION_SEQUENCE}
    msgs = [(records.TOPIC_ACTIONS, start, encode_record(actions, start)[1])]
    joint = _joint_messages(joint_states, start)
    if joint:
        topics[records.TOPIC_JOINT_STATES] = records.TYPE_JOINT_STATE
        msgs.extend(joint)
    custom = {"ros_difftransfer.kind": "demo", "ros_difftransfer.task": actions.task}
    return _write_bag(path, topics, msgs, custom)
