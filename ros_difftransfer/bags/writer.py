"""Writing rosbag2 bags: a raw-CDR writer, and the bags of a transfer run and of a demonstration.

Bags are directories laid out as ``ros2 bag record`` (Jazzy) lays them out: ``metadata.yaml``
(version 9) plus ``<dirname>_0.mcap`` whose channels carry ``offered_qos_profiles`` and
``topic_type_hash`` metadata, ``ros2msg`` schemas and ``cdr`` messages. An existing path is
never overwritten.

metadata.yaml is written when a bag is opened (and again when a topic is added or the writer
flushes), not only when it is closed, so that a bag whose writer was killed still says what it
is; :mod:`.reindex` makes such a bag whole again.
"""

from __future__ import annotations

import io
import os
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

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
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import Channel, McapWriter, write_channel, write_string

from ros_difftransfer.bags.cdr import type_definition
from ros_difftransfer.bags.errors import BagError

ROS_DISTRO = "jazzy"  # the distro whose message definitions and bag layout these bags use
# rmw's "infinite" duration as rosbag2 (Jazzy) writes it into metadata.yaml.
_INFINITE = QosTime(9223372036, 854775807)


def make_qos(*, reliable: bool = True, transient_local: bool = False, depth: int = 10) -> Qos:
    """A QoS profile for ``offered_qos_profiles`` (keep_last, infinite deadlines).

    ``transient_local=True`` marks a latched topic, which ``ros2 bag play``
    republishes latched.
    """
    return Qos(
        QosHistory.KEEP_LAST,
        int(depth),
        QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        _INFINITE,
        _INFINITE,
        QosLiveliness.AUTOMATIC,
        _INFINITE,
        False,
    )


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
        self.channels.append(
            Channel(connection.id, connection.msgtype, connection.topic, ext.serialization_format, metadata.getvalue())
        )
        self.channel_stats[connection.id] = 0
        write_channel(self.chunk.bio, self.channels[-1], self.schemas)

    def close(self, version: int, metadata: str) -> None:
        super().close(version, _jazzy_distro(metadata))


def _jazzy_distro(metadata: str) -> str:
    """rosbags writes ``ros_distro: rosbags``; the bag's types and layout are Jazzy's."""
    return metadata.replace("ros_distro: rosbags", f"ros_distro: {ROS_DISTRO}")


class _Writer(Writer):
    STORAGE_PLUGINS = {StoragePlugin.MCAP: _McapStorage}  # type: ignore[dict-item]

    def write_metadata(self) -> None:
        """metadata.yaml of what was written so far (rosbags writes it only at close), replaced
        atomically; the same layout as rosbags' closing one, for an uncompressed MCAP bag."""
        assert self.storage is not None
        start = self.min_timestamp if self.counts and any(self.counts.values()) else 0
        duration = max(0, self.max_timestamp - self.min_timestamp) if start else 0
        count = sum(self.counts.values())
        name = self.storage.path.name
        info = {
            "version": self.version,
            "storage_identifier": "mcap",
            "relative_file_paths": [name],
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": c.topic,
                        "type": c.msgtype,
                        "serialization_format": c.ext.serialization_format,
                        "offered_qos_profiles": dump_qos_v9(c.ext.offered_qos_profiles),
                        "type_description_hash": c.digest,
                    },
                    "message_count": self.counts[c.id],
                }
                for c in self.connections
                if isinstance(c.ext, ConnectionExtRosbag2)
            ],
            "compression_format": "",
            "compression_mode": "",
            "files": [
                {
                    "path": name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": count,
                }
            ],
            "custom_data": self.custom_data or None,
            "ros_distro": ROS_DISTRO,
        }
        tmp = self.metapath.with_suffix(".yaml.tmp")
        tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False), "utf8")
        tmp.replace(self.metapath)

    def flush(self) -> None:
        """End the pending MCAP chunk, hand the file to the OS, rewrite metadata.yaml."""
        storage = self.storage
        assert isinstance(storage, _McapStorage)
        if storage.chunk.bio.tell():
            storage.close_chunk()
        storage.bio.flush()
        self.write_metadata()

    def close(self) -> None:
        super().close()
        self.metapath.write_text(_jazzy_distro(self.metapath.read_text("utf8")), "utf8")


def refuse_existing(path: Path) -> None:
    if os.path.lexists(path):
        raise FileExistsError(
            f"{path} already exists; refusing to overwrite a bag. Choose a new path or remove the old bag first."
        )


class RawBagWriter:
    """Writes already-serialized CDR messages into a new rosbag2 MCAP bag.

    For a recorder that subscribes with ``raw=True`` and so gets the exact wire
    bytes. ``topics`` maps topic name to ROS type (``pkg/msg/Name``); more can be
    added with :meth:`add_topic`. Types must be known to :func:`typestore` or
    given as ``.msg`` text in ``msgdefs``. Use as a context manager; the bag is
    finalized (footer, index, metadata.yaml) even if the body raises, so what
    was recorded is kept. Messages are buffered in 1 MiB chunks before they
    reach the disk; with ``flush_period_s`` a message waits at most that long
    (see :meth:`flush`, which a recorder also calls from a timer), so a writer
    killed at any moment loses at most the last ``flush_period_s`` of messages.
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
        flush_period_s: float | None = None,
    ) -> None:
        self.path = Path(path)
        refuse_existing(self.path)
        if flush_period_s is not None and not flush_period_s > 0:
            raise ValueError(f"flush_period_s must be > 0 seconds (or None), got {flush_period_s!r}")
        self.flush_period_s = flush_period_s
        self._oldest_unflushed: float | None = None  # time.monotonic() of the oldest message not on disk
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

    def add_topic(
        self,
        topic: str,
        msgtype: str,
        *,
        latched: bool | None = None,
        qos: Qos | Sequence[Qos] | None = None,
        msgdef: str | None = None,
        rihs01: str | None = None,
    ) -> None:
        """Declare a topic (before or after opening); its type must be resolvable.

        ``qos`` gives the topic's offered profiles (as the constructor's ``qos`` does) and
        ``msgdef`` the ``.msg`` text of a type that :func:`typestore` does not know. With
        ``rihs01`` too, ``msgdef`` is a schema as a bag recorded it (with its dependencies) and
        is stored verbatim with that type hash, the type looked up nowhere (reindexing)."""
        if qos is not None:
            self._qos[topic] = qos
        if msgdef is not None and rihs01 is None:
            self._msgdefs.setdefault(msgtype, msgdef)
        if not isinstance(topic, str) or not topic.startswith("/"):
            raise ValueError(f"topic {topic!r} must be an absolute name starting with '/'")
        if topic in self._pending or topic in self._conns:
            have = (self._pending.get(topic) or (self._conns[topic].msgtype,))[0]
            if have != msgtype:
                raise ValueError(f"topic {topic} is already declared with type {have}")
            return
        if msgdef is None or rihs01 is None:
            msgdef, rihs01 = type_definition(msgtype, self._msgdefs)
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
            topic, msgtype, msgdef=msgdef, rihs01=rihs01, offered_qos_profiles=profiles
        )
        self._writer.write_metadata()

    def open(self) -> RawBagWriter:
        """Create the bag directory and its .mcap file."""
        if self._writer is not None or self._closed:
            raise BagError(f"{self.path}: RawBagWriter can be opened only once")
        refuse_existing(self.path)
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
        writer.write_metadata()
        return self

    def write(self, topic: str, timestamp_ns: int, raw_cdr: bytes | bytearray | memoryview) -> None:
        """Append one serialized message received at ``timestamp_ns`` (ns since epoch)."""
        if self._writer is None:
            raise BagError(f"{self.path}: writer is not open (use 'with RawBagWriter(...)')")
        conn = self._conns.get(topic)
        if conn is None:
            raise KeyError(
                f"topic {topic!r} was not declared for {self.path}; declared: "
                f"{sorted(self._conns)} (use add_topic first)"
            )
        if not isinstance(raw_cdr, (bytes, bytearray, memoryview)):
            raise TypeError(
                f"raw_cdr for {topic} must be bytes, got {type(raw_cdr).__name__} "
                "(subscribe with raw=True, or serialize the message first)"
            )
        data = bytes(raw_cdr)
        if len(data) < 4 or data[0] != 0 or data[1] > 0x0B:
            raise ValueError(
                f"message for {topic} is not serialized CDR (no 4-byte encapsulation "
                f"header, starts {data[:4].hex() or 'empty'}); record with raw=True"
            )
        ts = int(timestamp_ns)
        if ts < 0:
            raise ValueError(f"timestamp_ns must be >= 0, got {ts}")
        self._writer.write(conn, ts, data)
        self.counts[topic] += 1
        now = time.monotonic()
        if self._oldest_unflushed is None:
            self._oldest_unflushed = now
        if self.flush_period_s is not None and now - self._oldest_unflushed >= self.flush_period_s:
            self.flush()

    @property
    def unflushed_s(self) -> float | None:
        """How long the oldest message not yet on disk has waited (None: every message is)."""
        return None if self._oldest_unflushed is None else time.monotonic() - self._oldest_unflushed

    def flush(self) -> None:
        """Put every message written so far on disk: end the current MCAP chunk, hand the file to
        the OS (so it survives the process being killed, not the machine losing power) and
        rewrite metadata.yaml with the counts so far."""
        if self._writer is None:
            raise BagError(f"{self.path}: writer is not open")
        try:
            self._writer.flush()
        except OSError as exc:
            raise BagError(f"{self.path}: cannot write to the bag: {exc}") from exc
        self._oldest_unflushed = None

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

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._writer is not None:
            if exc_type is None:
                self.close()
            else:  # keep what was recorded, but let the original exception through
                try:
                    self.close()
                except Exception:
                    pass
