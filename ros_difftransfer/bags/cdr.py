"""CDR encoding of the project's records, and the message definitions behind it.

The project's message types are registered from the ``.msg`` files in ``msgs_schemas/`` next
to the package; ``std_msgs``, ``sensor_msgs`` and ``builtin_interfaces`` come from the rosbags
Jazzy typestore. Pure Python on top of ``rosbags``: no rclpy.
"""

from __future__ import annotations

import re
import struct
from collections.abc import Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from ros_difftransfer.bags import records
from ros_difftransfer.bags.errors import BagError
from ros_difftransfer.bags.records import (
    ActionRecord,
    HopRecord,
    JointStateFrame,
    Record,
    SceneFrame,
    SceneShape,
    SummaryRecord,
    TrajectoryRecord,
    message_fields,
    record_from_fields,
)

#: The project's interface definitions, found relative to the package (not installed ROS).
MSG_DIR = Path(__file__).resolve().parents[2] / "msgs_schemas" / "difftransfer_interfaces" / "msg"
MSG_PACKAGE = "difftransfer_interfaces"
#: TransferSummary as it was before its limit fields and, before those, its benchmark fields
#: (the words of the fields each lacks), to read the bags recorded then, newest first.
LEGACY_SUMMARIES: dict[str, tuple[str, ...]] = {
    f"{MSG_PACKAGE}/msg/TransferSummaryNoLimits": ("limit_",),
    f"{MSG_PACKAGE}/msg/TransferSummaryNoBenchmark": ("limit_", "benchmark"),
}

_MSGTYPE_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*/(msg|srv|action)/[A-Za-z][A-Za-z0-9_]*$")


@lru_cache(maxsize=1)
def typestore() -> Typestore:
    """The rosbags Jazzy typestore with the project's messages registered from MSG_DIR.

    Cached: the project's ``.msg`` files are parsed once per process.
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    files = sorted(MSG_DIR.glob("*.msg")) if MSG_DIR.is_dir() else []
    if not files:
        raise BagError(
            f"no .msg files in {MSG_DIR}: the difftransfer_interfaces definitions are "
            "needed to encode/decode the project's messages (is msgs_schemas/ next to "
            "the ros_difftransfer package?)"
        )
    types: dict[str, Any] = {}
    for msg_file in files:
        name = f"{MSG_PACKAGE}/msg/{msg_file.stem}"
        try:
            types.update(get_types_from_msg(msg_file.read_text(encoding="utf-8"), name))
        except Exception as exc:  # rosbags' parser raises several error types
            raise BagError(f"{msg_file}: cannot parse the message definition: {exc}") from exc
    legacy = MSG_DIR / "TransferSummary.msg"
    if legacy.is_file():  # summaries recorded before some of its fields: decoded by `deserialize`
        lines = [line for line in legacy.read_text(encoding="utf-8").splitlines() if not line.lstrip().startswith("#")]
        for name, lacks in LEGACY_SUMMARIES.items():
            text = "\n".join(line for line in lines if not any(word in line for word in lacks))
            types.update(get_types_from_msg(text, name))
    try:
        store.register(types)
    except Exception as exc:
        raise BagError(f"{MSG_DIR}: cannot register the message types: {exc}") from exc
    return store


@lru_cache(maxsize=1)
def _jazzy_store() -> Typestore:
    """The plain Jazzy store, for standard types when MSG_DIR may be absent."""
    if MSG_DIR.is_dir():
        return typestore()
    return get_typestore(Stores.ROS2_JAZZY)


def is_project_type(msgtype: str) -> bool:
    """Whether ``msgtype`` is one of difftransfer_interfaces' (defined by MSG_DIR)."""
    return msgtype.startswith(MSG_PACKAGE + "/")


def store_for(msgtype: str) -> Typestore:
    """The typestore that decodes ``msgtype``: the project's for its own types, Jazzy's otherwise."""
    return typestore() if is_project_type(msgtype) else _jazzy_store()


def type_definition(msgtype: str, msgdefs: Mapping[str, str] | None = None) -> tuple[str, str]:
    """The ros2msg definition text (with dependencies) and RIHS01 hash of ``msgtype``.

    Known types come from :func:`typestore`; others need their ``.msg`` text in
    ``msgdefs`` (registered into a private copy, so the shared store stays clean).
    """
    if not _MSGTYPE_RE.match(msgtype):
        raise ValueError(
            f"message type {msgtype!r} is not in ROS 2 form 'package/msg/Name' (e.g. 'sensor_msgs/msg/JointState')"
        )
    store = store_for(msgtype)
    if msgdefs and msgtype in msgdefs and msgtype not in store.fielddefs:
        store = get_typestore(Stores.ROS2_JAZZY)
        if MSG_DIR.is_dir():
            own = {k: v for k, v in typestore().fielddefs.items() if is_project_type(k)}
            store.register(own)  # keep the project's types resolvable
        try:
            store.register(get_types_from_msg(msgdefs[msgtype], msgtype))
        except Exception as exc:
            raise ValueError(f"cannot parse the definition given for {msgtype}: {exc}") from exc
    if msgtype not in store.fielddefs:
        if is_project_type(msgtype):
            raise ValueError(f"{msgtype} is not defined by any .msg file in {MSG_DIR}")
        raise ValueError(
            f"unknown message type {msgtype!r}: it is neither in rosbags' Jazzy typestore "
            f"nor in {MSG_DIR}; pass its .msg text as msgdefs={{{msgtype!r}: ...}}"
        )
    try:
        msgdef, _ = store.generate_msgdef(msgtype, ros_version=2)
        rihs01 = store.hash_rihs01(msgtype)
    except Exception as exc:
        raise ValueError(f"cannot build the definition/hash of {msgtype}: {exc}") from exc
    return msgdef, rihs01


# --------------------------------------------------------------------------- records -> messages


def _header(store: Typestore, stamp_ns: int, frame_id: str = "") -> Any:
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    time_cls = store.types["builtin_interfaces/msg/Time"]
    return store.types["std_msgs/msg/Header"](stamp=time_cls(sec=sec, nanosec=nanosec), frame_id=frame_id)


def _to_msg(record: Record, stamp_ns: int) -> tuple[str, Any]:
    """The rosbags message object (and its type) for a record."""
    store = typestore()
    if isinstance(record, ActionRecord):
        return records.TYPE_ACTION_SEQUENCE, store.types[records.TYPE_ACTION_SEQUENCE](
            header=_header(store, stamp_ns), **message_fields(record)
        )
    if isinstance(record, HopRecord):
        return records.TYPE_PATH_HOP, store.types[records.TYPE_PATH_HOP](**message_fields(record))
    if isinstance(record, SummaryRecord):
        return records.TYPE_TRANSFER_SUMMARY, store.types[records.TYPE_TRANSFER_SUMMARY](
            header=_header(store, stamp_ns), **message_fields(record)
        )
    if isinstance(record, JointStateFrame):
        return records.TYPE_JOINT_STATE, store.types[records.TYPE_JOINT_STATE](
            header=_header(store, stamp_ns),
            name=list(record.names),
            position=record.position,
            velocity=record.velocity,
            effort=np.zeros(0),
        )
    if isinstance(record, TrajectoryRecord):
        t, empty = store.types, np.zeros(0)
        points = []
        for k, (q, s) in enumerate(zip(record.positions, record.times, strict=True)):
            sec, nanosec = divmod(int(round(float(s) * 1e9)), 1_000_000_000)
            points.append(
                t["trajectory_msgs/msg/JointTrajectoryPoint"](
                    positions=np.ascontiguousarray(q),
                    velocities=np.ascontiguousarray(record.velocities[k]) if len(record.velocities) else empty,
                    accelerations=np.ascontiguousarray(record.accelerations[k]) if len(record.accelerations) else empty,
                    effort=empty,
                    time_from_start=t["builtin_interfaces/msg/Duration"](sec=sec, nanosec=nanosec),
                )
            )
        return records.TYPE_JOINT_TRAJECTORY, t[records.TYPE_JOINT_TRAJECTORY](
            header=_header(store, 0), joint_names=list(record.joint_names), points=points
        )
    raise TypeError(f"cannot encode {type(record).__name__}; expected one of the *Record types")


def _serialize(msg: Any, msgtype: str) -> bytes:
    try:
        return bytes(typestore().serialize_cdr(msg, msgtype))
    except (struct.error, OverflowError, ValueError, TypeError) as exc:
        raise ValueError(f"cannot encode a {msgtype}: a field is out of range ({exc})") from exc


def encode_record(record: Record, stamp_ns: int = 0) -> tuple[str, bytes]:
    """Serialize a record to (ROS msgtype, CDR bytes), header stamped at ``stamp_ns``.

    Useful to publish raw CDR (rclpy accepts bytes) exactly as the bags hold it.
    """
    msgtype, msg = _to_msg(record, stamp_ns)
    return msgtype, _serialize(msg, msgtype)


def encode_transfer_path(
    task: str, method: str, delta_target: np.ndarray, hops: Sequence[HopRecord], stamp_ns: int
) -> bytes:
    """The CDR bytes of a TransferPath: every hop of one run, in order."""
    store = typestore()
    hop_cls = store.types[records.TYPE_PATH_HOP]
    msg = store.types[records.TYPE_TRANSFER_PATH](
        header=_header(store, stamp_ns),
        task=task,
        method=method,
        delta_target=delta_target,
        hops=[hop_cls(**message_fields(h)) for h in hops],
    )
    return _serialize(msg, records.TYPE_TRANSFER_PATH)


def encode_tf(frame: SceneFrame, stamp_ns: int) -> bytes:
    """The CDR bytes of a tf2_msgs/TFMessage: every transform of the frame, stamped ``stamp_ns``."""
    store = typestore()
    t = store.types
    transforms = [
        t["geometry_msgs/msg/TransformStamped"](
            header=_header(store, stamp_ns, parent),
            child_frame_id=child,
            transform=t["geometry_msgs/msg/Transform"](
                translation=t["geometry_msgs/msg/Vector3"](x=float(p[0]), y=float(p[1]), z=float(p[2])),
                rotation=t["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
            ),
        )
        for parent, child, p, q in zip(frame.parents, frame.children, frame.translations, frame.rotations, strict=True)
    ]
    return _serialize(t[records.TYPE_TF_MESSAGE](transforms=transforms), records.TYPE_TF_MESSAGE)


def encode_markers(shapes: Sequence[SceneShape], stamp_ns: int) -> bytes:
    """The CDR bytes of a visualization_msgs/MarkerArray: one ADD, frame-locked Marker per shape,
    stamped ``stamp_ns``, that never expires (each message redraws the whole scene)."""
    store = typestore()
    t = store.types
    duration = t["builtin_interfaces/msg/Duration"]
    empty_image = t["sensor_msgs/msg/CompressedImage"](header=_header(store, 0), format="", data=np.zeros(0, np.uint8))
    no_mesh = t["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8))
    markers = []
    for s in shapes:
        p, q, k, c = s.position, s.orientation, s.scale, s.color
        markers.append(
            t["visualization_msgs/msg/Marker"](
                header=_header(store, stamp_ns, s.frame_id),
                ns=s.ns,
                id=s.id,
                type=s.shape,
                action=0,
                pose=t["geometry_msgs/msg/Pose"](
                    position=t["geometry_msgs/msg/Point"](x=float(p[0]), y=float(p[1]), z=float(p[2])),
                    orientation=t["geometry_msgs/msg/Quaternion"](
                        x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])
                    ),
                ),
                scale=t["geometry_msgs/msg/Vector3"](x=float(k[0]), y=float(k[1]), z=float(k[2])),
                color=t["std_msgs/msg/ColorRGBA"](r=float(c[0]), g=float(c[1]), b=float(c[2]), a=float(c[3])),
                lifetime=duration(sec=0, nanosec=0),
                frame_locked=True,
                points=[],
                colors=[],
                texture_resource="",
                texture=empty_image,
                uv_coordinates=[],
                text="",
                mesh_resource="",
                mesh_file=no_mesh,
                mesh_use_embedded_materials=False,
            )
        )
    return _serialize(t[records.TYPE_MARKER_ARRAY](markers=markers), records.TYPE_MARKER_ARRAY)


# --------------------------------------------------------------------------- messages -> records


def record_from_msg(msg: Any, msgtype: str, t: float = 0.0) -> Any:
    """A record (or list of hops, for TransferPath) from a rosbags message object."""
    if msgtype == records.TYPE_ACTION_SEQUENCE:
        return record_from_fields(ActionRecord, msg)
    if msgtype == records.TYPE_PATH_HOP:
        return record_from_fields(HopRecord, msg)
    if msgtype == records.TYPE_TRANSFER_PATH:
        return [record_from_fields(HopRecord, h) for h in msg.hops]
    if msgtype == records.TYPE_TRANSFER_SUMMARY:
        return record_from_fields(SummaryRecord, msg)
    if msgtype == records.TYPE_JOINT_STATE:
        return JointStateFrame(t=t, names=list(msg.name), position=msg.position, velocity=msg.velocity)
    if msgtype == records.TYPE_JOINT_TRAJECTORY:
        m, n = len(msg.joint_names), len(msg.points)

        def rows(name: str) -> np.ndarray:
            values = [getattr(p, name) for p in msg.points]
            return np.array(values, float).reshape(n, m) if all(len(v) for v in values) and n else np.zeros((0, m))

        return TrajectoryRecord(
            list(msg.joint_names),
            rows("positions"),
            [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points],
            rows("velocities"),
            rows("accelerations"),
        )
    raise ValueError(f"no record type for {msgtype}")


def deserialize(raw_cdr: bytes, msgtype: str) -> Any:
    """The rosbags message object of ``msgtype`` in ``raw_cdr`` (raises what rosbags raises); a
    TransferSummary recorded before its limit or benchmark fields is read by its older definition."""
    store = store_for(msgtype)
    try:
        return store.deserialize_cdr(raw_cdr, msgtype)
    except Exception:
        if msgtype != records.TYPE_TRANSFER_SUMMARY:
            raise
        for i, legacy in enumerate(LEGACY_SUMMARIES):
            try:
                return store.deserialize_cdr(raw_cdr, legacy)
            except Exception:
                if i == len(LEGACY_SUMMARIES) - 1:
                    raise


def decode_record(msgtype: str, raw_cdr: bytes) -> Any:
    """Inverse of :func:`encode_record` (a TransferPath decodes to its list of hops)."""
    try:
        msg = deserialize(raw_cdr, msgtype)
        return record_from_msg(msg, msgtype)
    except BagError:
        raise
    except Exception as exc:
        raise BagError(f"cannot decode a {msgtype} from {len(raw_cdr)} CDR bytes: {exc}") from exc
