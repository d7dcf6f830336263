"""Reading rosbag2 bags, tolerant of bags whose writer was killed.

:class:`BagReader` resolves a bag (a directory with metadata.yaml, or an ``.mcap`` file) and
exposes its topics, their recorded QoS and its messages in time order; the ``read_*``
functions decode the project's records from it. A missing metadata.yaml is worked around by
reading the ``.mcap`` files directly, and a truncated ``.mcap`` is read up to its last complete
record (with a :class:`BagTruncatedWarning`). Anything that cannot be read raises
:class:`BagError` naming the file and the problem.
"""

from __future__ import annotations

import heapq
import os
import warnings
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path, PurePath
from typing import Any

import yaml
from rosbags.interfaces import Qos
from rosbags.rosbag2.metadata import parse_qos

from ros_difftransfer.bags.cdr import deserialize, record_from_msg
from ros_difftransfer.bags.errors import BagError, BagNotFoundError, BagTruncatedWarning
from ros_difftransfer.bags.records import (
    TOPIC_ACTIONS,
    TOPIC_JOINT_STATES,
    TOPIC_JOINT_TRAJECTORY,
    TOPIC_PATH,
    TOPIC_PROGRESS,
    TOPIC_SUMMARY,
    TYPE_ACTION_SEQUENCE,
    TYPE_JOINT_STATE,
    TYPE_JOINT_TRAJECTORY,
    TYPE_PATH_HOP,
    TYPE_TRANSFER_PATH,
    TYPE_TRANSFER_SUMMARY,
    ActionRecord,
    HopRecord,
    JointStateFrame,
    SummaryRecord,
    TrajectoryRecord,
)
from ros_difftransfer.bags.sources import RawMessage, RosbagsSource, Source, file_index, open_mcap


class BagReader:
    """A resolved bag: its storage files, metadata.yaml (if any), topics, QoS and messages.

    ``path`` is a bag directory or one ``.mcap`` file. Opening reads the indexes (or scans a
    truncated file), not the messages; :meth:`messages` streams them. Disagreements between
    metadata.yaml and the storage, and recovered truncations, are listed in ``problems`` (and
    the truncations warned about with BagTruncatedWarning unless ``warn`` is False).
    Raises BagNotFoundError for a missing path, BagError for anything that is not a readable bag.
    """

    def __init__(self, path: str | os.PathLike[str], *, warn: bool = True) -> None:
        self.path = Path(path)
        self.problems: list[str] = []
        self.metadata: dict[str, Any] | None = None
        self.storage = "mcap"
        if not self.path.exists():
            raise BagNotFoundError(f"{self.path}: no such bag (expected a rosbag2 directory or an .mcap file)")
        if self.path.is_file():
            if self.path.suffix != ".mcap":
                raise BagError(
                    f"{self.path}: not an .mcap file; pass the bag directory (with metadata.yaml) or its .mcap file"
                )
            self.files = [self.path]
            self._sources = [open_mcap(self.path)]
        else:
            self.files, self._sources = self._open_dir()
        self.problems.extend(s.problem for s in self._sources if s.problem)
        self._check_metadata()
        if warn:
            for src in self._sources:
                if src.problem:
                    warnings.warn(src.problem, BagTruncatedWarning, stacklevel=3)

    def _open_dir(self) -> tuple[list[Path], list[Source]]:
        metapath = self.path / "metadata.yaml"
        if metapath.exists():
            try:
                doc = yaml.safe_load(metapath.read_text(encoding="utf-8"))
                info = doc["rosbag2_bagfile_information"]
                if not isinstance(info, dict):
                    raise TypeError("rosbag2_bagfile_information is not a mapping")
                self.metadata = info
            except Exception as exc:
                self.problems.append(f"{metapath} is unreadable ({exc}); reading the .mcap files directly")
        else:
            self.problems.append(
                f"{metapath} is missing (the writer was probably killed "
                "before closing the bag); reading the .mcap files directly"
            )
        if self.metadata is not None:
            meta = self.metadata
            self.storage = str(meta.get("storage_identifier", "mcap"))
            files = [self.path / PurePath(str(x)).name for x in meta.get("relative_file_paths") or []]
            missing = [f.name for f in files if not f.exists()]
            if missing:
                raise BagError(f"{self.path}: metadata.yaml lists {missing} but they are not in the bag directory")
            compression = str(meta.get("compression_mode") or "").lower()
            if self.storage != "mcap" or compression in ("file", "message"):
                try:  # rosbags' directory reader handles sqlite3 and file/message compression
                    return files, [RosbagsSource(self.path)]
                except Exception as exc:
                    raise BagError(f"{self.path}: cannot read this {self.storage} bag: {exc}") from exc
            if files:
                return files, [open_mcap(f) for f in files]
        files = sorted(self.path.glob("*.mcap"), key=file_index)
        if not files:
            raise BagError(f"{self.path}: no metadata.yaml storage files and no .mcap file: not a rosbag2 MCAP bag")
        return files, [open_mcap(f) for f in files]

    def _check_metadata(self) -> None:
        """Note where metadata.yaml disagrees with the storage (counts, QoS)."""
        if self.metadata is None or self.storage != "mcap":
            return
        try:
            listed = {t["topic_metadata"]["name"]: t for t in self.metadata.get("topics_with_message_count") or []}
        except (TypeError, KeyError):
            self.problems.append(f"{self.path}/metadata.yaml: malformed topic list")
            return
        stored = self.topics()
        for topic, entry in listed.items():
            if topic not in stored:
                self.problems.append(
                    f"metadata.yaml lists {entry.get('message_count')} "
                    f"messages on {topic}, which the storage does not hold"
                )
        for topic, info in stored.items():
            entry = listed.get(topic)
            if entry is None:
                self.problems.append(f"metadata.yaml does not list {topic}")
                continue
            if int(entry.get("message_count", -1)) != info["count"]:
                self.problems.append(
                    f"metadata.yaml lists {entry.get('message_count')} messages on {topic} "
                    f"but the storage holds {info['count']}"
                )
            try:
                qos = parse_qos(entry["topic_metadata"].get("offered_qos_profiles", []))
            except Exception:
                qos = None
            if any(c.topic == topic and c.qos != qos for s in self._sources for c in s.conns):
                self.problems.append(
                    f"offered_qos_profiles of {topic} differ between metadata.yaml and the "
                    "MCAP channel; rosbags' directory reader silently reads 0 messages then"
                )

    def topics(self) -> dict[str, dict[str, Any]]:
        """Topic name -> {name, type, count, serialization_format}, counted in the storage."""
        out: dict[str, dict[str, Any]] = {}
        for src in self._sources:
            for c in src.conns:
                t = out.setdefault(
                    c.topic,
                    {"name": c.topic, "type": c.msgtype, "count": 0, "serialization_format": c.serialization_format},
                )
                t["count"] += c.count
                if t["type"] != c.msgtype:
                    t["type"] = f"{t['type']}|{c.msgtype}"
        return out

    def qos(self) -> dict[str, list[Qos]]:
        """Topic name -> the offered QoS profiles recorded on its channels (empty when none).

        From the storage's channels, so it also works for a bag without metadata.yaml."""
        out: dict[str, list[Qos]] = {}
        for src in self._sources:
            for conn in src.conns:
                have = out.setdefault(conn.topic, [])
                have.extend(q for q in conn.qos if q not in have)
        return out

    @property
    def message_count(self) -> int:
        """Messages in the storage (what a truncated file still holds)."""
        return sum(s.message_count for s in self._sources)

    @property
    def start_ns(self) -> int | None:
        """Receive time of the first message, ns since the epoch (None for an empty bag)."""
        starts = [s.start_ns for s in self._sources if s.start_ns is not None]
        return min(starts) if starts else None

    @property
    def end_ns(self) -> int | None:
        """Receive time of the last message (None for an empty bag)."""
        ends = [s.end_ns for s in self._sources if s.end_ns is not None]
        return max(ends) if ends else None

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
        """(topic, msgtype, timestamp_ns, raw CDR) in time order; ``topics`` filters (None: all)."""
        wanted = None if topics is None else set(topics)
        streams = [s.messages(wanted) for s in self._sources]
        if len(streams) == 1:
            return streams[0]
        return heapq.merge(*streams, key=lambda m: m[2])

    @property
    def complete(self) -> bool:
        """Whether the bag was closed by its writer: metadata.yaml and every file's footer."""
        return self.metadata is not None and all(s.complete for s in self._sources)


def iter_raw_messages(
    path: str | os.PathLike[str], topics: Iterable[str] | None = None
) -> Iterator[tuple[str, str, int, bytes]]:
    """Yield (topic, msgtype, timestamp_ns, raw CDR) of a bag in time order.

    For a player that republishes raw CDR. ``topics`` filters (None: all);
    equal timestamps keep their write order. Works on a bag directory or an
    .mcap file, including ones truncated by a killed writer.
    """
    return BagReader(path).messages(topics)  # opened now, so a bad path fails at the call


def _decode_on(bag: BagReader, topic: str, expected: Sequence[str]) -> Iterator[tuple[int, str, Any]]:
    """Yield (timestamp, msgtype, rosbags message) on ``topic``, checking the type."""
    info = bag.topics().get(topic)
    if info is not None and info["type"] not in expected:
        raise BagError(f"{bag.path}: {topic} has type {info['type']}, expected {' or '.join(expected)}")
    for _, msgtype, ts, raw in bag.messages([topic]):
        try:
            yield ts, msgtype, deserialize(raw, msgtype)
        except Exception as exc:
            raise BagError(
                f"{bag.path}: a message on {topic} at t={ts} ns is not a valid {msgtype} "
                f"({exc}); was the bag written with a different version of its definition?"
            ) from exc


def _records(bag: BagReader, topic: str, msgtype: str) -> list[Any]:
    out = []
    for ts, ty, msg in _decode_on(bag, topic, (msgtype,)):
        try:
            out.append(record_from_msg(msg, ty))
        except (ValueError, TypeError) as exc:
            raise BagError(f"{bag.path}: inconsistent {ty} on {topic} at t={ts} ns: {exc}") from exc
    return out


def _missing(bag: BagReader, topic: str) -> BagError:
    have = ", ".join(sorted(bag.topics())) or "none"
    extra = "; " + "; ".join(bag.problems) if bag.problems else ""
    return BagError(f"{bag.path}: no message on {topic} (topics in the bag: {have}){extra}")


def _last(path: str | os.PathLike[str], topic: str, msgtype: str) -> Any:
    """The last record of ``msgtype`` on ``topic``; BagError naming the bag's topics when it has none."""
    bag = BagReader(path)
    records = _records(bag, topic, msgtype)
    if not records:
        raise _missing(bag, topic)
    return records[-1]


def read_actions(path: str | os.PathLike[str], topic: str = TOPIC_ACTIONS) -> ActionRecord:
    """The last ActionSequence on ``topic`` (default: the final actions)."""
    return _last(path, topic, TYPE_ACTION_SEQUENCE)


def read_hops(path: str | os.PathLike[str]) -> list[HopRecord]:
    """The hops of the last TransferPath; without one, the PathHop progress messages.

    Falls back to TOPIC_PROGRESS so that a run killed before publishing its path
    still shows its attempts. Empty when the bag has neither (e.g. a demo bag).
    """
    bag = BagReader(path)
    paths = _records(bag, TOPIC_PATH, TYPE_TRANSFER_PATH)
    if paths:
        return paths[-1]
    return _records(bag, TOPIC_PROGRESS, TYPE_PATH_HOP)


def read_summary(path: str | os.PathLike[str]) -> SummaryRecord | None:
    """The last TransferSummary, or None if the bag has none."""
    records = _records(BagReader(path), TOPIC_SUMMARY, TYPE_TRANSFER_SUMMARY)
    return records[-1] if records else None


def read_joint_trajectory(path: str | os.PathLike[str], topic: str = TOPIC_JOINT_TRAJECTORY) -> TrajectoryRecord:
    """The last JointTrajectory on ``topic`` (a result bag's final actions, as a controller takes them)."""
    return _last(path, topic, TYPE_JOINT_TRAJECTORY)


def read_joint_states(path: str | os.PathLike[str], topic: str = TOPIC_JOINT_STATES) -> list[JointStateFrame]:
    """All JointState messages, with t = receive time - the bag's first message time."""
    bag = BagReader(path)
    start = bag.start_ns or 0
    frames = []
    for ts, _, msg in _decode_on(bag, topic, (TYPE_JOINT_STATE,)):
        try:
            frames.append(
                JointStateFrame(
                    t=(ts - start) / 1e9, names=list(msg.name), position=msg.position, velocity=msg.velocity
                )
            )
        except ValueError as exc:
            raise BagError(f"{bag.path}: inconsistent JointState on {topic} at t={ts} ns: {exc}") from exc
    return frames


def topic_qos(path: str | os.PathLike[str]) -> dict[str, list[Qos]]:
    """The recorded offered QoS profiles of every topic of a bag (see :meth:`BagReader.qos`)."""
    return BagReader(path, warn=False).qos()
