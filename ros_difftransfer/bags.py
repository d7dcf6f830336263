"""Rosbag2 bags (MCAP storage, metadata.yaml version 9) for Diff-Transfer results.

This module is the project's one place that writes and reads bags. It is pure
Python on top of ``rosbags`` (rosbag2 layout, CDR serialization, RIHS01 type
hashes) and ``mcap`` (recovery of truncated files); it never imports rclpy, so
the library core can produce and inspect bags on machines without ROS.

Bags are directories laid out as ``ros2 bag record`` (Jazzy) lays them out:
``metadata.yaml`` plus ``<dirname>_0.mcap`` whose channels carry
``offered_qos_profiles`` and ``topic_type_hash`` metadata. The project's message
types are registered from the ``.msg`` files in ``msgs_schemas/`` next to the
package; ``std_msgs``, ``sensor_msgs`` and ``builtin_interfaces`` come from the
rosbags Jazzy typestore.

Reading is tolerant of bags whose writer was killed: a missing metadata.yaml
is worked around by reading the ``.mcap`` files directly, and a truncated
``.mcap`` is read up to its last complete record (with a
:class:`BagTruncatedWarning`). Anything that cannot be read raises
:class:`BagError` naming the file and the problem.
"""

from __future__ import annotations

import heapq
import io
import math
import os
import re
import shutil
import struct
import time
import warnings
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, fields
from datetime import datetime, timezone
from functools import lru_cache
from pathlib import Path, PurePath
from types import TracebackType
from typing import Any

import numpy as np
import yaml
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.rosbag2.storage_mcap import Channel, McapWriter, write_channel, write_string
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

__all__ = [
    "MSG_DIR",
    "TOPIC_ACTIONS",
    "TOPIC_JOINT_STATES",
    "TOPIC_PATH",
    "TOPIC_PROGRESS",
    "TOPIC_SOURCE_ACTIONS",
    "TOPIC_SUMMARY",
    "TYPE_ACTION_SEQUENCE",
    "TYPE_JOINT_STATE",
    "TYPE_PATH_HOP",
    "TYPE_TRANSFER_PATH",
    "TYPE_TRANSFER_SUMMARY",
    "ActionRecord",
    "BagError",
    "BagNotFoundError",
    "BagTruncatedWarning",
    "HopRecord",
    "JointStateFrame",
    "RawBagWriter",
    "SummaryRecord",
    "bag_info",
    "decode_record",
    "encode_record",
    "format_bag_info",
    "iter_raw_messages",
    "make_qos",
    "read_actions",
    "read_hops",
    "read_joint_states",
    "read_summary",
    "typestore",
    "write_demo_bag",
    "write_result_bag",
]

# --------------------------------------------------------------------------- constants

TOPIC_SOURCE_ACTIONS = "/difftransfer/source_actions"
TOPIC_ACTIONS = "/difftransfer/actions"
TOPIC_PATH = "/difftransfer/path"
TOPIC_PROGRESS = "/difftransfer/progress"
TOPIC_SUMMARY = "/difftransfer/summary"
TOPIC_JOINT_STATES = "/joint_states"

TYPE_ACTION_SEQUENCE = "difftransfer_interfaces/msg/ActionSequence"
TYPE_PATH_HOP = "difftransfer_interfaces/msg/PathHop"
TYPE_TRANSFER_PATH = "difftransfer_interfaces/msg/TransferPath"
TYPE_TRANSFER_SUMMARY = "difftransfer_interfaces/msg/TransferSummary"
TYPE_JOINT_STATE = "sensor_msgs/msg/JointState"

#: The project's interface definitions, found relative to the package (not installed ROS).
MSG_DIR = Path(__file__).resolve().parents[1] / "msgs_schemas" / "difftransfer_interfaces" / "msg"
_MSG_PACKAGE = "difftransfer_interfaces"
ROS_DISTRO = "jazzy"  # the distro whose message definitions and bag layout these bags use

_MCAP_MAGIC = b"\x89MCAP0\r\n"
_OP_HEADER, _OP_FOOTER = 0x01, 0x02
_MSGTYPE_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*/(msg|srv|action)/[A-Za-z][A-Za-z0-9_]*$")
# rmw's "infinite" duration as rosbag2 (Jazzy) writes it into metadata.yaml.
_INFINITE = QosTime(9223372036, 854775807)


# --------------------------------------------------------------------------- errors


class BagError(RuntimeError):
    """A bag cannot be written or read; the message names the file and the problem."""


class BagNotFoundError(BagError, FileNotFoundError):
    """The bag path does not exist (also a FileNotFoundError)."""


class BagTruncatedWarning(UserWarning):
    """A bag was cut short (writer killed); only the data up to the cut is returned."""


# --------------------------------------------------------------------------- typestore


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
        name = f"{_MSG_PACKAGE}/msg/{msg_file.stem}"
        try:
            types.update(get_types_from_msg(msg_file.read_text(encoding="utf-8"), name))
        except Exception as exc:  # rosbags' parser raises several error types
            raise BagError(f"{msg_file}: cannot parse the message definition: {exc}") from exc
    try:
        store.register(types)
    except Exception as exc:
        raise BagError(f"{MSG_DIR}: cannot register the message types: {exc}") from exc
    return store


def _type_definition(
    msgtype: str, msgdefs: Mapping[str, str] | None = None
) -> tuple[str, str]:
    """The ros2msg definition text (with dependencies) and RIHS01 hash of ``msgtype``.

    Known types come from :func:`typestore`; others need their ``.msg`` text in
    ``msgdefs`` (registered into a private copy, so the shared store stays clean).
    """
    if not _MSGTYPE_RE.match(msgtype):
        raise ValueError(
            f"message type {msgtype!r} is not in ROS 2 form 'package/msg/Name' "
            "(e.g. 'sensor_msgs/msg/JointState')"
        )
    store = typestore() if msgtype.startswith(_MSG_PACKAGE + "/") else _jazzy_store()
    if msgdefs and msgtype in msgdefs and msgtype not in store.fielddefs:
        store = get_typestore(Stores.ROS2_JAZZY)
        if MSG_DIR.is_dir():
            own = {k: v for k, v in typestore().fielddefs.items() if k.startswith(_MSG_PACKAGE + "/")}
            store.register(own)  # keep the project's types resolvable
        try:
            store.register(get_types_from_msg(msgdefs[msgtype], msgtype))
        except Exception as exc:
            raise ValueError(f"cannot parse the definition given for {msgtype}: {exc}") from exc
    if msgtype not in store.fielddefs:
        if msgtype.startswith(_MSG_PACKAGE + "/"):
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


@lru_cache(maxsize=1)
def _jazzy_store() -> Typestore:
    """The plain Jazzy store, for standard types when MSG_DIR may be absent."""
    if MSG_DIR.is_dir():
        return typestore()
    return get_typestore(Stores.ROS2_JAZZY)


# --------------------------------------------------------------------------- records


def _f64(value: Any, name: str, shape: tuple[int | None, ...] | None = None) -> np.ndarray:
    """``value`` as a float64 array (copied), checking its shape; ``None`` in shape is free."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric, got {value!r}") from exc
    if shape is not None:
        ok = arr.ndim == len(shape) and all(s is None or s == a for s, a in zip(shape, arr.shape))
        if not ok:
            want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
            raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    return arr


class _ArrayEq:
    """Field-wise equality that compares numpy arrays by value (dataclass eq cannot)."""

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        for f in fields(self):  # type: ignore[arg-type]
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                if not np.array_equal(np.asarray(a), np.asarray(b)):
                    return False
            elif a != b:
                return False
        return True

    __hash__ = None  # type: ignore[assignment]


@dataclass(eq=False)
class ActionRecord(_ArrayEq):
    """An action sequence for one task and object pose change (ActionSequence.msg).

    ``actuator_targets`` is (T, m) with one column per entry of ``joint_names``;
    in the message it is flattened row-major (step, joint) and ``steps`` = T.
    """

    task: str
    scene_file: str
    scene_sha256: str
    delta: np.ndarray
    control_dt: float
    joint_names: list[str]
    actuator_targets: np.ndarray
    initial_qpos: np.ndarray
    initial_qvel: np.ndarray

    def __post_init__(self) -> None:
        self.task, self.scene_file, self.scene_sha256 = (
            str(self.task), str(self.scene_file), str(self.scene_sha256))
        self.joint_names = [str(n) for n in self.joint_names]
        m = len(self.joint_names)
        self.delta = _f64(self.delta, "ActionRecord.delta", (6,))
        self.control_dt = float(self.control_dt)
        if not (math.isfinite(self.control_dt) and self.control_dt > 0):
            raise ValueError(f"ActionRecord.control_dt must be > 0 seconds, got {self.control_dt}")
        self.actuator_targets = _f64(
            self.actuator_targets, f"ActionRecord.actuator_targets (T, m={m} joints)", (None, m))
        self.initial_qpos = _f64(self.initial_qpos, "ActionRecord.initial_qpos", (m,))
        self.initial_qvel = _f64(self.initial_qvel, "ActionRecord.initial_qvel", (m,))

    @property
    def steps(self) -> int:
        """T, the number of control steps."""
        return int(self.actuator_targets.shape[0])


@dataclass(eq=False)
class HopRecord(_ArrayEq):
    """One transferStep attempt of the path search (PathHop.msg)."""

    hop_index: int
    delta: np.ndarray
    iterations: int
    loss: float
    distance: float
    accepted: bool
    q_value: float

    def __post_init__(self) -> None:
        self.hop_index = int(self.hop_index)
        self.delta = _f64(self.delta, "HopRecord.delta", (6,))
        self.iterations = int(self.iterations)
        self.loss, self.distance, self.q_value = (
            float(self.loss), float(self.distance), float(self.q_value))
        self.accepted = bool(self.accepted)


@dataclass(eq=False)
class SummaryRecord(_ArrayEq):
    """The outcome of one transfer run (TransferSummary.msg without its header)."""

    task: str
    method: str
    seed: int
    delta_target: np.ndarray
    success: bool
    iterations: int
    subtasks: int
    rejected: int
    rollouts: int
    distance: float
    distance_unit: str
    wall_s: float
    params_yaml: str

    def __post_init__(self) -> None:
        self.task, self.method = str(self.task), str(self.method)
        self.seed = int(self.seed)
        self.delta_target = _f64(self.delta_target, "SummaryRecord.delta_target", (None,))
        self.success = bool(self.success)
        self.iterations, self.subtasks = int(self.iterations), int(self.subtasks)
        self.rejected, self.rollouts = int(self.rejected), int(self.rollouts)
        self.distance, self.wall_s = float(self.distance), float(self.wall_s)
        self.distance_unit, self.params_yaml = str(self.distance_unit), str(self.params_yaml)


@dataclass(eq=False)
class JointStateFrame(_ArrayEq):
    """One sensor_msgs/JointState sample, ``t`` seconds after the bag's start.

    ``position`` and ``velocity`` are each either empty or one value per name,
    as in ROS.
    """

    t: float
    names: list[str]
    position: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        self.t = float(self.t)
        if not (math.isfinite(self.t) and self.t >= 0):
            raise ValueError(f"JointStateFrame.t must be >= 0 seconds from start, got {self.t}")
        self.names = [str(n) for n in self.names]
        n = len(self.names)
        for attr in ("position", "velocity"):
            arr = _f64(getattr(self, attr), f"JointStateFrame.{attr}", (None,))
            if arr.size not in (0, n):
                raise ValueError(
                    f"JointStateFrame.{attr} has {arr.size} values for {n} names "
                    "(must be empty or one per name)")
            setattr(self, attr, arr)


Record = ActionRecord | HopRecord | SummaryRecord | JointStateFrame


# --------------------------------------------------------------------------- CDR encode/decode


def _header(store: Typestore, stamp_ns: int) -> Any:
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    time_cls = store.types["builtin_interfaces/msg/Time"]
    return store.types["std_msgs/msg/Header"](stamp=time_cls(sec=sec, nanosec=nanosec), frame_id="")


def _hop_msg(store: Typestore, hop: HopRecord) -> Any:
    return store.types[TYPE_PATH_HOP](
        hop_index=hop.hop_index, delta=hop.delta, iterations=hop.iterations, loss=hop.loss,
        distance=hop.distance, accepted=hop.accepted, q_value=hop.q_value)


def _to_msg(record: Record, stamp_ns: int) -> tuple[str, Any]:
    """The rosbags message object (and its type) for a record."""
    store = typestore()
    if isinstance(record, ActionRecord):
        return TYPE_ACTION_SEQUENCE, store.types[TYPE_ACTION_SEQUENCE](
            header=_header(store, stamp_ns), task=record.task, scene_file=record.scene_file,
            scene_sha256=record.scene_sha256, delta=record.delta, control_dt=record.control_dt,
            joint_names=list(record.joint_names), steps=record.steps,
            actuator_targets=np.ascontiguousarray(record.actuator_targets).reshape(-1),
            initial_qpos=record.initial_qpos, initial_qvel=record.initial_qvel)
    if isinstance(record, HopRecord):
        return TYPE_PATH_HOP, _hop_msg(store, record)
    if isinstance(record, SummaryRecord):
        return TYPE_TRANSFER_SUMMARY, store.types[TYPE_TRANSFER_SUMMARY](
            header=_header(store, stamp_ns), task=record.task, method=record.method,
            seed=record.seed, delta_target=record.delta_target, success=record.success,
            iterations=record.iterations, subtasks=record.subtasks, rejected=record.rejected,
            rollouts=record.rollouts, distance=record.distance,
            distance_unit=record.distance_unit, wall_s=record.wall_s,
            params_yaml=record.params_yaml)
    if isinstance(record, JointStateFrame):
        return TYPE_JOINT_STATE, store.types[TYPE_JOINT_STATE](
            header=_header(store, stamp_ns), name=list(record.names),
            position=record.position, velocity=record.velocity, effort=np.zeros(0))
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


def _transfer_path_cdr(task: str, method: str, delta_target: np.ndarray,
                       hops: Sequence[HopRecord], stamp_ns: int) -> bytes:
    store = typestore()
    msg = store.types[TYPE_TRANSFER_PATH](
        header=_header(store, stamp_ns), task=task, method=method,
        delta_target=delta_target, hops=[_hop_msg(store, h) for h in hops])
    return _serialize(msg, TYPE_TRANSFER_PATH)


def _hop_from_msg(msg: Any) -> HopRecord:
    return HopRecord(hop_index=msg.hop_index, delta=msg.delta, iterations=msg.iterations,
                     loss=msg.loss, distance=msg.distance, accepted=msg.accepted,
                     q_value=msg.q_value)


def _from_msg(msg: Any, msgtype: str, t: float = 0.0) -> Any:
    """A record (or list of hops, for TransferPath) from a rosbags message object."""
    if msgtype == TYPE_ACTION_SEQUENCE:
        m = len(msg.joint_names)
        flat = np.asarray(msg.actuator_targets, dtype=np.float64)
        if flat.size != int(msg.steps) * m:
            raise ValueError(
                f"actuator_targets holds {flat.size} values but steps*joints = "
                f"{msg.steps}*{m} = {int(msg.steps) * m}")
        return ActionRecord(
            task=msg.task, scene_file=msg.scene_file, scene_sha256=msg.scene_sha256,
            delta=msg.delta, control_dt=msg.control_dt, joint_names=list(msg.joint_names),
            actuator_targets=flat.reshape(int(msg.steps), m),
            initial_qpos=msg.initial_qpos, initial_qvel=msg.initial_qvel)
    if msgtype == TYPE_PATH_HOP:
        return _hop_from_msg(msg)
    if msgtype == TYPE_TRANSFER_PATH:
        return [_hop_from_msg(h) for h in msg.hops]
    if msgtype == TYPE_TRANSFER_SUMMARY:
        return SummaryRecord(
            task=msg.task, method=msg.method, seed=msg.seed, delta_target=msg.delta_target,
            success=msg.success, iterations=msg.iterations, subtasks=msg.subtasks,
            rejected=msg.rejected, rollouts=msg.rollouts, distance=msg.distance,
            distance_unit=msg.distance_unit, wall_s=msg.wall_s, params_yaml=msg.params_yaml)
    if msgtype == TYPE_JOINT_STATE:
        return JointStateFrame(t=t, names=list(msg.name), position=msg.position,
                               velocity=msg.velocity)
    raise ValueError(f"no record type for {msgtype}")


def decode_record(msgtype: str, raw_cdr: bytes) -> Any:
    """Inverse of :func:`encode_record` (a TransferPath decodes to its list of hops)."""
    try:
        msg = typestore().deserialize_cdr(raw_cdr, msgtype)
        return _from_msg(msg, msgtype)
    except BagError:
        raise
    except Exception as exc:
        raise BagError(f"cannot decode a {msgtype} from {len(raw_cdr)} CDR bytes: {exc}") from exc


# --------------------------------------------------------------------------- writing


def make_qos(*, reliable: bool = True, transient_local: bool = False, depth: int = 10) -> Qos:
    """A QoS profile for ``offered_qos_profiles`` (keep_last, infinite deadlines).

    ``transient_local=True`` marks a latched topic, which ``ros2 bag play``
    republishes latched.
    """
    return Qos(
        QosHistory.KEEP_LAST, int(depth),
        QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        _INFINITE, _INFINITE, QosLiveliness.AUTOMATIC, _INFINITE, False)


class _McapStorage(McapWriter):
    """rosbags' MCAP writer, with ``ros2 bag record``'s file name and channel metadata.

    rosbags names the file ``<bag>.mcap`` and puts only ``offered_qos_profiles``
    on channels; ros2 bag (Jazzy) writes ``<bag>_0.mcap`` and also ``topic_type_hash``.
    """

    def __init__(self, path: Path, compression: Any) -> None:
        super().__init__(path, compression)  # creates <bag>.mcap and writes its header
        self.bio.close()
        target = path / f"{path.name}_0.mcap"
        self.path.rename(target)
        self.path = target
        self.bio = target.open("r+b")
        self.bio.seek(0, os.SEEK_END)

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        metadata = io.BytesIO()
        write_string(metadata, "offered_qos_profiles")
        write_string(metadata, offered_qos_profiles)
        if connection.digest:
            write_string(metadata, "topic_type_hash")
            write_string(metadata, connection.digest)
        ext = connection.ext
        assert isinstance(ext, ConnectionExtRosbag2)
        self.channels.append(Channel(connection.id, connection.msgtype, connection.topic,
                                     ext.serialization_format, metadata.getvalue()))
        self.channel_stats[connection.id] = 0
        write_channel(self.chunk.bio, self.channels[-1], self.schemas)

    def close(self, version: int, metadata: str) -> None:
        super().close(version, _jazzy_distro(metadata))


def _jazzy_distro(metadata: str) -> str:
    """rosbags writes ``ros_distro: rosbags``; the bag's types and layout are Jazzy's."""
    return metadata.replace("ros_distro: rosbags", f"ros_distro: {ROS_DISTRO}")


class _Writer(Writer):
    STORAGE_PLUGINS = {StoragePlugin.MCAP: _McapStorage}  # type: ignore[dict-item]

    def close(self) -> None:
        super().close()
        self.metapath.write_text(_jazzy_distro(self.metapath.read_text("utf8")), "utf8")


def _refuse_existing(path: Path) -> None:
    if os.path.lexists(path):
        raise FileExistsError(
            f"{path} already exists; refusing to overwrite a bag. "
            "Choose a new path or remove the old bag first.")


class RawBagWriter:
    """Writes already-serialized CDR messages into a new rosbag2 MCAP bag.

    For a recorder that subscribes with ``raw=True`` and so gets the exact wire
    bytes. ``topics`` maps topic name to ROS type (``pkg/msg/Name``); more can be
    added with :meth:`add_topic`. Types must be known to :func:`typestore` or
    given as ``.msg`` text in ``msgdefs``. Use as a context manager; the bag is
    finalized (footer, index, metadata.yaml) even if the body raises, so what
    was recorded is kept. Messages are buffered in 1 MiB chunks before they
    reach the disk.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        topics: Mapping[str, str] | None = None,
        *,
        latched: Iterable[str] = (),
        qos: Mapping[str, Qos | Sequence[Qos]] | None = None,
        msgdefs: Mapping[str, str] | None = None,
        custom_data: Mapping[str, str] | None = None,
    ) -> None:
        self.path = Path(path)
        _refuse_existing(self.path)
        self._latched = set(latched)
        self._qos = dict(qos or {})
        self._msgdefs = dict(msgdefs or {})
        self._custom = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self._pending: dict[str, tuple[str, str, str, list[Qos]]] = {}
        self._conns: dict[str, Connection] = {}
        self._writer: _Writer | None = None
        self._closed = False
        self.counts: dict[str, int] = {}
        for topic, msgtype in (topics or {}).items():
            self.add_topic(topic, msgtype)

    def add_topic(self, topic: str, msgtype: str, *, latched: bool | None = None,
                  qos: Qos | Sequence[Qos] | None = None, msgdef: str | None = None) -> None:
        """Declare a topic (before or after opening); its type must be resolvable.

        ``qos`` gives the topic's offered profiles (as the constructor's ``qos`` does) and
        ``msgdef`` the ``.msg`` text of a type that :func:`typestore` does not know."""
        if qos is not None:
            self._qos[topic] = qos
        if msgdef is not None:
            self._msgdefs.setdefault(msgtype, msgdef)
        if not isinstance(topic, str) or not topic.startswith("/"):
            raise ValueError(f"topic {topic!r} must be an absolute name starting with '/'")
        if topic in self._pending or topic in self._conns:
            have = (self._pending.get(topic) or (self._conns[topic].msgtype,))[0]
            if have != msgtype:
                raise ValueError(f"topic {topic} is already declared with type {have}")
            return
        msgdef, rihs01 = _type_definition(msgtype, self._msgdefs)
        profile = self._qos.get(topic)
        if profile is None:
            is_latched = topic in self._latched if latched is None else latched
            profiles = [make_qos(transient_local=is_latched, depth=1 if is_latched else 10)]
        else:
            profiles = [profile] if isinstance(profile, Qos) else list(profile)
        self._pending[topic] = (msgtype, msgdef, rihs01, profiles)
        self.counts[topic] = 0
        if self._writer is not None:
            self._connect(topic)

    def _connect(self, topic: str) -> None:
        assert self._writer is not None
        msgtype, msgdef, rihs01, profiles = self._pending.pop(topic)
        self._conns[topic] = self._writer.add_connection(
            topic, msgtype, msgdef=msgdef, rihs01=rihs01, offered_qos_profiles=profiles)

    def open(self) -> RawBagWriter:
        """Create the bag directory and its .mcap file."""
        if self._writer is not None or self._closed:
            raise BagError(f"{self.path}: RawBagWriter can be opened only once")
        _refuse_existing(self.path)
        writer = _Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        for key, value in self._custom.items():
            writer.set_custom_data(key, value)
        try:
            writer.open()
        except Exception as exc:
            raise BagError(f"{self.path}: cannot create the bag: {exc}") from exc
        self._writer = writer
        for topic in list(self._pending):
            self._connect(topic)
        return self

    def write(self, topic: str, timestamp_ns: int, raw_cdr: bytes | bytearray | memoryview) -> None:
        """Append one serialized message received at ``timestamp_ns`` (ns since epoch)."""
        if self._writer is None:
            raise BagError(f"{self.path}: writer is not open (use 'with RawBagWriter(...)')")
        conn = self._conns.get(topic)
        if conn is None:
            raise KeyError(
                f"topic {topic!r} was not declared for {self.path}; declared: "
                f"{sorted(self._conns)} (use add_topic first)")
        if not isinstance(raw_cdr, (bytes, bytearray, memoryview)):
            raise TypeError(
                f"raw_cdr for {topic} must be bytes, got {type(raw_cdr).__name__} "
                "(subscribe with raw=True, or serialize the message first)")
        data = bytes(raw_cdr)
        if len(data) < 4 or data[0] != 0 or data[1] > 0x0B:
            raise ValueError(
                f"message for {topic} is not serialized CDR (no 4-byte encapsulation "
                f"header, starts {data[:4].hex() or 'empty'}); record with raw=True")
        ts = int(timestamp_ns)
        if ts < 0:
            raise ValueError(f"timestamp_ns must be >= 0, got {ts}")
        self._writer.write(conn, ts, data)
        self.counts[topic] += 1

    def close(self) -> Path:
        """Finalize the bag: MCAP summary and footer, then metadata.yaml."""
        if self._writer is None:
            if not self._closed:
                raise BagError(f"{self.path}: writer was never opened")
            return self.path
        writer, self._writer = self._writer, None
        self._closed = True
        try:
            writer.close()
        except Exception as exc:
            raise BagError(f"{self.path}: could not finalize the bag: {exc}") from exc
        return self.path

    def __enter__(self) -> RawBagWriter:
        return self.open()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._writer is not None:
            if exc_type is None:
                self.close()
            else:  # keep what was recorded, but let the original exception through
                try:
                    self.close()
                except Exception:
                    pass


_LATCHED_TOPICS = (TOPIC_SOURCE_ACTIONS, TOPIC_ACTIONS, TOPIC_PATH, TOPIC_SUMMARY)


def _write_bag(path: Path, topics: dict[str, str],
               messages: list[tuple[str, int, bytes]], custom: dict[str, str]) -> Path:
    """Write pre-encoded messages; on failure remove the directory this call created."""
    _refuse_existing(path)
    writer = RawBagWriter(path, topics, latched=_LATCHED_TOPICS, custom_data=custom)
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
        out.append((TOPIC_JOINT_STATES, ts, encode_record(frame, ts)[1]))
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
) -> Path:
    """Write the bag of one transfer run; returns its directory.

    Topics: TOPIC_ACTIONS (final actions), TOPIC_SOURCE_ACTIONS (if ``source``),
    TOPIC_PATH (one TransferPath with all hops), TOPIC_PROGRESS (one PathHop per
    hop), TOPIC_SUMMARY (if ``summary``), TOPIC_JOINT_STATES at start + t. All
    but the joint states are stamped at ``start_ns`` (default: now).
    ``delta_target`` defaults to the summary's, else to ``actions.delta``.
    Refuses to overwrite an existing path (FileExistsError).
    """
    path = Path(path)
    _refuse_existing(path)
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
    target = _f64(delta_target, "delta_target", (None,))
    start = _start(start_ns)

    topics: dict[str, str] = {}
    msgs: list[tuple[str, int, bytes]] = []

    def add(topic: str, msgtype: str, raw: bytes, ts: int = start) -> None:
        topics.setdefault(topic, msgtype)
        msgs.append((topic, ts, raw))

    if source is not None:
        add(TOPIC_SOURCE_ACTIONS, TYPE_ACTION_SEQUENCE, encode_record(source, start)[1])
    add(TOPIC_ACTIONS, TYPE_ACTION_SEQUENCE, encode_record(actions, start)[1])
    add(TOPIC_PATH, TYPE_TRANSFER_PATH,
        _transfer_path_cdr(actions.task, str(method), target, hops, start))
    for hop in hops:
        add(TOPIC_PROGRESS, TYPE_PATH_HOP, encode_record(hop, start)[1])
    if summary is not None:
        add(TOPIC_SUMMARY, TYPE_TRANSFER_SUMMARY, encode_record(summary, start)[1])
    joint = _joint_messages(joint_states, start)
    if joint:
        topics[TOPIC_JOINT_STATES] = TYPE_JOINT_STATE
        msgs.extend(joint)
    custom = {"ros_difftransfer.kind": "result", "ros_difftransfer.task": actions.task,
              "ros_difftransfer.method": str(method)}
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
    _refuse_existing(path)
    if not isinstance(actions, ActionRecord):
        raise TypeError(f"actions must be an ActionRecord, got {type(actions).__name__}")
    start = _start(start_ns)
    topics = {TOPIC_ACTIONS: TYPE_ACTION_SEQUENCE}
    msgs = [(TOPIC_ACTIONS, start, encode_record(actions, start)[1])]
    joint = _joint_messages(joint_states, start)
    if joint:
        topics[TOPIC_JOINT_STATES] = TYPE_JOINT_STATE
        msgs.extend(joint)
    custom = {"ros_difftransfer.kind": "demo", "ros_difftransfer.task": actions.task}
    return _write_bag(path, topics, msgs, custom)


# --------------------------------------------------------------------------- reading

RawMessage = tuple[str, str, int, bytes]


@dataclass
class _Conn:
    """One channel of one storage file."""

    topic: str
    msgtype: str
    count: int
    serialization_format: str
    qos: list[Qos]


class _Source:
    """One storage file (or a whole non-MCAP bag) that yields messages in time order."""

    label: Path
    conns: list[_Conn]
    start_ns: int | None  # first message
    end_ns: int | None  # last message
    message_count: int
    complete: bool = True
    problem: str | None = None

    def messages(self, topics: set[str] | None) -> Iterator[RawMessage]:
        raise NotImplementedError


class _RosbagsSource(_Source):
    """Read with rosbags: an indexed .mcap file, or a bag directory (sqlite3/compressed)."""

    def __init__(self, target: Path) -> None:
        self.label = target
        with Reader(target) as reader:
            self.conns = [
                _Conn(c.topic, c.msgtype, c.msgcount,
                      getattr(c.ext, "serialization_format", "cdr"),
                      list(getattr(c.ext, "offered_qos_profiles", [])))
                for c in reader.connections]
            self.message_count = reader.message_count
            has = reader.message_count > 0
            self.start_ns = reader.start_time if has else None
            self.end_ns = reader.end_time - 1 if has else None  # rosbags reports last + 1

    def messages(self, topics: set[str] | None) -> Iterator[RawMessage]:
        try:
            with Reader(self.label) as reader:
                conns = [c for c in reader.connections if topics is None or c.topic in topics]
                if not conns:
                    return
                for conn, ts, data in reader.messages(conns):
                    yield conn.topic, conn.msgtype, ts, bytes(data)
        except BagError:
            raise
        except Exception as exc:
            raise BagError(f"{self.label}: cannot read messages: {exc}") from exc


class _Bounded(io.RawIOBase):
    """A read-only view of the first ``end`` bytes of a file."""

    def __init__(self, fh: io.BufferedReader, end: int) -> None:
        self._fh, self._end = fh, end

    def readable(self) -> bool:
        return True

    def readinto(self, buf: Any) -> int:
        n = min(len(buf), self._end - self._fh.tell())
        if n <= 0:
            return 0
        data = self._fh.read(n)
        buf[: len(data)] = data
        return len(data)


def _channel_qos(metadata: Mapping[str, str]) -> list[Qos]:
    try:
        return parse_qos(metadata.get("offered_qos_profiles", ""))
    except Exception:
        return []


class _RecoveredSource(_Source):
    """A .mcap without footer (writer killed), read with ``mcap`` up to its last complete record."""

    def __init__(self, target: Path, cause: BaseException) -> None:
        from mcap.exceptions import EndOfFile
        from mcap.records import Channel as McapChannel
        from mcap.records import Message as McapMessage
        from mcap.records import Schema as McapSchema
        from mcap.stream_reader import StreamReader

        self.label = target
        size = target.stat().st_size
        with target.open("rb") as fh:
            magic = fh.read(8)
            if len(magic) == 0:
                raise BagError(f"{target}: the file is empty (the writer stopped before "
                               "writing anything); there is nothing to read")
            if magic != _MCAP_MAGIC[: len(magic)] or len(magic) < 8:
                raise BagError(f"{target}: not an MCAP file (bad magic {magic[:8]!r})")
            end, complete, pos = 8, False, 8
            while True:  # find the end of the last record that is wholly in the file
                head = fh.read(9)
                if len(head) < 9:
                    break
                opcode, length = struct.unpack("<BQ", head)
                if pos + 9 + length > size:
                    break
                pos += 9 + length
                end = pos
                if opcode == _OP_FOOTER:
                    complete = True
                    break
                fh.seek(pos)
            if complete:  # the file is whole, so its problem is not truncation
                raise BagError(f"{target}: cannot read this MCAP file: {cause}") from cause
            fh.seek(0)
            schemas: dict[int, str] = {}
            channels: dict[int, tuple[str, str, str, list[Qos]]] = {}
            found: list[tuple[int, int, int, bytes]] = []
            stop: str | None = None
            reader = StreamReader(io.BufferedReader(_Bounded(fh, end)), validate_crcs=True)
            try:
                for rec in reader.records:
                    if isinstance(rec, McapSchema):
                        schemas[rec.id] = rec.name
                    elif isinstance(rec, McapChannel):
                        channels[rec.id] = (rec.topic, schemas.get(rec.schema_id, ""),
                                            rec.message_encoding, _channel_qos(rec.metadata))
                    elif isinstance(rec, McapMessage) and rec.channel_id in channels:
                        found.append((rec.log_time, len(found), rec.channel_id, bytes(rec.data)))
            except EndOfFile:
                pass
            except Exception as exc:  # corrupt data inside the intact part: stop there
                stop = f"; reading stopped early at corrupt data ({exc})"
        found.sort()
        counts: dict[int, int] = {}
        for _, _, cid, _ in found:
            counts[cid] = counts.get(cid, 0) + 1
        self.conns = [_Conn(t, ty, counts.get(cid, 0), enc, q)
                      for cid, (t, ty, enc, q) in channels.items()]
        self._channels = channels
        self._found = found
        self.message_count = len(found)
        self.start_ns = found[0][0] if found else None
        self.end_ns = found[-1][0] if found else None
        self.complete = False
        self.problem = (
            f"{target} is truncated: no MCAP footer, {size - end} of {size} bytes at the end "
            f"are an incomplete record (the writer was probably killed); recovered "
            f"{len(found)} messages from the complete records before that{stop or ''}")

    def messages(self, topics: set[str] | None) -> Iterator[RawMessage]:
        for ts, _, cid, data in self._found:
            topic, msgtype, _, _ = self._channels[cid]
            if topics is None or topic in topics:
                yield topic, msgtype, ts, data


def _open_mcap(target: Path) -> _Source:
    try:
        return _RosbagsSource(target)
    except Exception as exc:  # rosbags rejects files without footer/summary: try recovery
        return _RecoveredSource(target, exc)


def _file_index(p: Path) -> tuple[int, str]:
    m = re.search(r"_(\d+)$", p.stem)
    return (int(m.group(1)) if m else -1, p.name)


class _Bag:
    """A resolved bag: its storage files, metadata.yaml (if any) and problems found."""

    def __init__(self, path: str | os.PathLike[str], *, warn: bool = True) -> None:
        self.path = Path(path)
        self.problems: list[str] = []
        self.metadata: dict[str, Any] | None = None
        self.storage = "mcap"
        if not self.path.exists():
            raise BagNotFoundError(
                f"{self.path}: no such bag (expected a rosbag2 directory or an .mcap file)")
        if self.path.is_file():
            if self.path.suffix != ".mcap":
                raise BagError(f"{self.path}: not an .mcap file; pass the bag directory "
                               "(with metadata.yaml) or its .mcap file")
            self.files = [self.path]
            self.sources = [_open_mcap(self.path)]
        else:
            self.files, self.sources = self._open_dir()
        self.problems.extend(s.problem for s in self.sources if s.problem)
        self._check_metadata()
        if warn:
            for src in self.sources:
                if src.problem:
                    warnings.warn(src.problem, BagTruncatedWarning, stacklevel=3)

    def _open_dir(self) -> tuple[list[Path], list[_Source]]:
        metapath = self.path / "metadata.yaml"
        if metapath.exists():
            try:
                doc = yaml.safe_load(metapath.read_text(encoding="utf-8"))
                info = doc["rosbag2_bagfile_information"]
                if not isinstance(info, dict):
                    raise TypeError("rosbag2_bagfile_information is not a mapping")
                self.metadata = info
            except Exception as exc:
                self.problems.append(f"{metapath} is unreadable ({exc}); reading the "
                                     ".mcap files directly")
        else:
            self.problems.append(f"{metapath} is missing (the writer was probably killed "
                                 "before closing the bag); reading the .mcap files directly")
        if self.metadata is not None:
            meta = self.metadata
            self.storage = str(meta.get("storage_identifier", "mcap"))
            files = [self.path / PurePath(str(x)).name
                     for x in meta.get("relative_file_paths") or []]
            missing = [f.name for f in files if not f.exists()]
            if missing:
                raise BagError(f"{self.path}: metadata.yaml lists {missing} but they are not "
                               "in the bag directory")
            compression = str(meta.get("compression_mode") or "").lower()
            if self.storage != "mcap" or compression in ("file", "message"):
                try:  # rosbags' directory reader handles sqlite3 and file/message compression
                    return files, [_RosbagsSource(self.path)]
                except Exception as exc:
                    raise BagError(f"{self.path}: cannot read this {self.storage} bag: {exc}") from exc
            if files:
                return files, [_open_mcap(f) for f in files]
        files = sorted(self.path.glob("*.mcap"), key=_file_index)
        if not files:
            raise BagError(f"{self.path}: no metadata.yaml storage files and no .mcap file: "
                           "not a rosbag2 MCAP bag")
        return files, [_open_mcap(f) for f in files]

    def _check_metadata(self) -> None:
        """Note where metadata.yaml disagrees with the storage (counts, QoS)."""
        if self.metadata is None or self.storage != "mcap":
            return
        try:
            listed = {t["topic_metadata"]["name"]: t for t in
                      self.metadata.get("topics_with_message_count") or []}
        except (TypeError, KeyError):
            self.problems.append(f"{self.path}/metadata.yaml: malformed topic list")
            return
        stored = self.topics()
        for topic, entry in listed.items():
            if topic not in stored:
                self.problems.append(f"metadata.yaml lists {entry.get('message_count')} "
                                     f"messages on {topic}, which the storage does not hold")
        for topic, info in stored.items():
            entry = listed.get(topic)
            if entry is None:
                self.problems.append(f"metadata.yaml does not list {topic}")
                continue
            if int(entry.get("message_count", -1)) != info["count"]:
                self.problems.append(
                    f"metadata.yaml lists {entry.get('message_count')} messages on {topic} "
                    f"but the storage holds {info['count']}")
            try:
                qos = parse_qos(entry["topic_metadata"].get("offered_qos_profiles", []))
            except Exception:
                qos = None
            if any(c.topic == topic and c.qos != qos for s in self.sources for c in s.conns):
                self.problems.append(
                    f"offered_qos_profiles of {topic} differ between metadata.yaml and the "
                    "MCAP channel; rosbags' directory reader silently reads 0 messages then")

    def topics(self) -> dict[str, dict[str, Any]]:
        out: dict[str, dict[str, Any]] = {}
        for src in self.sources:
            for c in src.conns:
                t = out.setdefault(c.topic, {"name": c.topic, "type": c.msgtype, "count": 0,
                                             "serialization_format": c.serialization_format})
                t["count"] += c.count
                if t["type"] != c.msgtype:
                    t["type"] = f"{t['type']}|{c.msgtype}"
        return out

    @property
    def start_ns(self) -> int | None:
        starts = [s.start_ns for s in self.sources if s.start_ns is not None]
        return min(starts) if starts else None

    @property
    def end_ns(self) -> int | None:
        ends = [s.end_ns for s in self.sources if s.end_ns is not None]
        return max(ends) if ends else None

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
        wanted = None if topics is None else set(topics)
        streams = [s.messages(wanted) for s in self.sources]
        if len(streams) == 1:
            return streams[0]
        return heapq.merge(*streams, key=lambda m: m[2])

    @property
    def complete(self) -> bool:
        return self.metadata is not None and all(s.complete for s in self.sources)


def iter_raw_messages(
    path: str | os.PathLike[str], topics: Iterable[str] | None = None
) -> Iterator[tuple[str, str, int, bytes]]:
    """Yield (topic, msgtype, timestamp_ns, raw CDR) of a bag in time order.

    For a player that republishes raw CDR. ``topics`` filters (None: all);
    equal timestamps keep their write order. Works on a bag directory or an
    .mcap file, including ones truncated by a killed writer.
    """
    return _Bag(path).messages(topics)  # opened now, so a bad path fails at the call


def _decode_on(bag: _Bag, topic: str, expected: Sequence[str]) -> Iterator[tuple[int, str, Any]]:
    """Yield (timestamp, msgtype, rosbags message) on ``topic``, checking the type."""
    info = bag.topics().get(topic)
    if info is not None and info["type"] not in expected:
        raise BagError(f"{bag.path}: {topic} has type {info['type']}, expected "
                       f"{' or '.join(expected)}")
    store = typestore() if any(t.startswith(_MSG_PACKAGE) for t in expected) else _jazzy_store()
    for _, msgtype, ts, raw in bag.messages([topic]):
        try:
            yield ts, msgtype, store.deserialize_cdr(raw, msgtype)
        except Exception as exc:
            raise BagError(
                f"{bag.path}: a message on {topic} at t={ts} ns is not a valid {msgtype} "
                f"({exc}); was the bag written with a different version of its definition?"
            ) from exc


def _records(bag: _Bag, topic: str, msgtype: str) -> list[Any]:
    out = []
    for ts, ty, msg in _decode_on(bag, topic, (msgtype,)):
        try:
            out.append(_from_msg(msg, ty))
        except (ValueError, TypeError) as exc:
            raise BagError(f"{bag.path}: inconsistent {ty} on {topic} at t={ts} ns: {exc}") from exc
    return out


def _missing(bag: _Bag, topic: str) -> BagError:
    have = ", ".join(sorted(bag.topics())) or "none"
    extra = "; " + "; ".join(bag.problems) if bag.problems else ""
    return BagError(f"{bag.path}: no message on {topic} (topics in the bag: {have}){extra}")


def read_actions(path: str | os.PathLike[str], topic: str = TOPIC_ACTIONS) -> ActionRecord:
    """The last ActionSequence on ``topic`` (default: the final actions)."""
    bag = _Bag(path)
    records = _records(bag, topic, TYPE_ACTION_SEQUENCE)
    if not records:
        raise _missing(bag, topic)
    return records[-1]


def read_hops(path: str | os.PathLike[str]) -> list[HopRecord]:
    """The hops of the last TransferPath; without one, the PathHop progress messages.

    Falls back to TOPIC_PROGRESS so that a run killed before publishing its path
    still shows its attempts. Empty when the bag has neither (e.g. a demo bag).
    """
    bag = _Bag(path)
    paths = _records(bag, TOPIC_PATH, TYPE_TRANSFER_PATH)
    if paths:
        return paths[-1]
    return _records(bag, TOPIC_PROGRESS, TYPE_PATH_HOP)


def read_summary(path: str | os.PathLike[str]) -> SummaryRecord | None:
    """The last TransferSummary, or None if the bag has none."""
    records = _records(_Bag(path), TOPIC_SUMMARY, TYPE_TRANSFER_SUMMARY)
    return records[-1] if records else None


def read_joint_states(
    path: str | os.PathLike[str], topic: str = TOPIC_JOINT_STATES
) -> list[JointStateFrame]:
    """All JointState messages, with t = receive time - the bag's first message time."""
    bag = _Bag(path)
    start = bag.start_ns or 0
    frames = []
    for ts, _, msg in _decode_on(bag, topic, (TYPE_JOINT_STATE,)):
        try:
            frames.append(JointStateFrame(t=(ts - start) / 1e9, names=list(msg.name),
                                          position=msg.position, velocity=msg.velocity))
        except ValueError as exc:
            raise BagError(f"{bag.path}: inconsistent JointState on {topic} at t={ts} ns: "
                           f"{exc}") from exc
    return frames


# --------------------------------------------------------------------------- info


def _iso(ns: int | None) -> str | None:
    if ns is None:
        return None
    sec, rem = divmod(ns, 1_000_000_000)
    stamp = datetime.fromtimestamp(sec, tz=timezone.utc).strftime("%Y-%m-%d %H:%M:%S")
    return f"{stamp}.{rem:09d} UTC"


def bag_info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """What ``ros2 bag info`` shows, as a dict (plus ``complete`` and ``problems``).

    Counts and times come from the storage files themselves (MCAP summary, or a
    scan of a truncated file), not from metadata.yaml; disagreements between the
    two are listed in ``problems``.
    """
    bag = _Bag(path, warn=False)
    start, end = bag.start_ns, bag.end_ns
    meta = bag.metadata or {}
    files = [{"path": f.name, "size_bytes": f.stat().st_size} for f in bag.files]
    return {
        "path": str(bag.path),
        "files": files,
        "size_bytes": sum(f["size_bytes"] for f in files),
        "storage": bag.storage,
        "version": meta.get("version"),
        "ros_distro": meta.get("ros_distro"),
        "custom_data": meta.get("custom_data") or {},
        "start_ns": start,
        "end_ns": end,
        "start": _iso(start),
        "end": _iso(end),
        "duration_s": (end - start) / 1e9 if start is not None and end is not None else 0.0,
        "message_count": sum(s.message_count for s in bag.sources),
        "topics": sorted(bag.topics().values(), key=lambda t: t["name"]),
        "complete": bag.complete,
        "problems": list(bag.problems),
    }


def _size(n: int) -> str:
    value = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024 or unit == "GiB":
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1024
    return f"{n} B"  # pragma: no cover


def format_bag_info(info: Mapping[str, Any]) -> str:
    """Render :func:`bag_info` output in the layout of ``ros2 bag info``."""

    def stamp(key: str) -> str:
        ns = info.get(f"{key}_ns")
        if ns is None:
            return "-"
        sec, rem = divmod(int(ns), 1_000_000_000)
        return f"{info.get(key)} ({sec}.{rem:09d})"

    pad = 19
    lines = [
        f"{'Files:':<{pad}}" + ("\n" + " " * pad).join(f["path"] for f in info["files"]),
        f"{'Bag size:':<{pad}}{_size(int(info['size_bytes']))}",
        f"{'Storage id:':<{pad}}{info['storage']}",
        f"{'ROS Distro:':<{pad}}{info.get('ros_distro') or '-'}",
        f"{'Duration:':<{pad}}{info['duration_s']:.9f}s",
        f"{'Start:':<{pad}}{stamp('start')}",
        f"{'End:':<{pad}}{stamp('end')}",
        f"{'Messages:':<{pad}}{info['message_count']}",
    ]
    topics = [f"Topic: {t['name']} | Type: {t['type']} | Count: {t['count']} | "
              f"Serialization Format: {t['serialization_format']}" for t in info["topics"]]
    lines.append(f"{'Topic information:':<{pad}}" + ("\n" + " " * pad).join(topics))
    if info.get("problems"):
        lines.append(f"{'Problems:':<{pad}}" + ("\n" + " " * pad).join(info["problems"]))
    return "\n".join(lines)
