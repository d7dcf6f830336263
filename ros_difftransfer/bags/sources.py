"""Where a bag reader's messages come from: rosbags for a whole bag, or a scan of the MCAP chunks a
killed writer left (no footer, no summary), bounded by what the metadata lists."""

from __future__ import annotations

import io
import re
import struct
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.exceptions import EndOfFile
from mcap.records import Channel as McapChannel
from mcap.records import Message as McapMessage
from mcap.records import Schema as McapSchema
from mcap.stream_reader import StreamReader
from rosbags.interfaces import Qos
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.metadata import parse_qos

from ros_difftransfer.bags.errors import BagError

MCAP_MAGIC = b"\x89MCAP0\r\n"
OP_FOOTER = 0x02
RawMessage = tuple[str, str, int, bytes]


@dataclass
class _Conn:
    """One channel of one storage file."""

    topic: str
    msgtype: str
    count: int
    serialization_format: str
    qos: list[Qos]


class Source:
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


class RosbagsSource(Source):
    """Read with rosbags: an indexed .mcap file, or a bag directory (sqlite3/compressed)."""

    def __init__(self, target: Path) -> None:
        self.label = target
        with Reader(target) as reader:
            self.conns = [
                _Conn(
                    c.topic,
                    c.msgtype,
                    c.msgcount,
                    getattr(c.ext, "serialization_format", "cdr"),
                    list(getattr(c.ext, "offered_qos_profiles", [])),
                )
                for c in reader.connections
            ]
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


@dataclass
class McapScan:
    """What a linear scan of an .mcap file found in its complete records (:func:`scan_mcap`).

    ``schemas`` and ``channels`` are the ``mcap`` library's records by id; ``messages`` are
    (log_time, file order, channel id, data), sorted. ``complete``: the file has its footer;
    ``end``: where its last complete record ends; ``stop``: why reading stopped early, if it did."""

    path: Path
    size: int
    end: int
    complete: bool
    schemas: dict[int, Any]
    channels: dict[int, Any]
    messages: list[tuple[int, int, int, bytes]]
    stop: str | None = None


def scan_mcap(target: Path) -> McapScan:
    """Read every complete record of an .mcap file, with or without its footer (a killed writer).

    Raises BagError when the file is empty or is not MCAP."""

    size = target.stat().st_size
    with target.open("rb") as fh:
        magic = fh.read(8)
        if len(magic) == 0:
            raise BagError(
                f"{target}: the file is empty (the writer stopped before writing anything); there is nothing to read"
            )
        if magic != MCAP_MAGIC[: len(magic)] or len(magic) < 8:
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
            if opcode == OP_FOOTER:
                complete = True
                break
            fh.seek(pos)
        fh.seek(0)
        schemas: dict[int, Any] = {}
        channels: dict[int, Any] = {}
        found: list[tuple[int, int, int, bytes]] = []
        stop: str | None = None
        reader = StreamReader(io.BufferedReader(_Bounded(fh, end)), validate_crcs=True)
        try:
            for rec in reader.records:
                if isinstance(rec, McapSchema):
                    schemas[rec.id] = rec
                elif isinstance(rec, McapChannel):
                    channels[rec.id] = rec
                elif isinstance(rec, McapMessage) and rec.channel_id in channels:
                    found.append((rec.log_time, len(found), rec.channel_id, bytes(rec.data)))
        except EndOfFile:
            pass
        except Exception as exc:  # corrupt data inside the intact part: stop there
            stop = f"reading stopped early at corrupt data ({exc})"
    found.sort()
    return McapScan(target, size, end, complete, schemas, channels, found, stop)


def channel_qos(channel: Any) -> list[Qos]:
    """The offered QoS profiles an MCAP channel record carries (empty when none or unreadable)."""
    return _channel_qos(channel.metadata)


class _RecoveredSource(Source):
    """A .mcap without footer (writer killed), read with ``mcap`` up to its last complete record."""

    def __init__(self, target: Path, cause: BaseException) -> None:
        self.label = target
        scan = scan_mcap(target)
        if scan.complete:  # the file is whole, so its problem is not truncation
            raise BagError(f"{target}: cannot read this MCAP file: {cause}") from cause
        channels = {
            cid: (
                ch.topic,
                scan.schemas[ch.schema_id].name if ch.schema_id in scan.schemas else "",
                ch.message_encoding,
                channel_qos(ch),
            )
            for cid, ch in scan.channels.items()
        }
        counts: dict[int, int] = {}
        for _, _, cid, _ in scan.messages:
            counts[cid] = counts.get(cid, 0) + 1
        self.conns = [_Conn(t, ty, counts.get(cid, 0), enc, q) for cid, (t, ty, enc, q) in channels.items()]
        self._channels = channels
        self._found = scan.messages
        self.message_count = len(scan.messages)
        self.start_ns = scan.messages[0][0] if scan.messages else None
        self.end_ns = scan.messages[-1][0] if scan.messages else None
        self.complete = False
        self.problem = (
            f"{target} is truncated: no MCAP footer, {scan.size - scan.end} of {scan.size} bytes at the end "
            f"are an incomplete record (the writer was probably killed); recovered "
            f"{len(scan.messages)} messages from the complete records before that"
            f"{'; ' + scan.stop if scan.stop else ''}; `difftransfer bag reindex` makes it whole"
        )

    def messages(self, topics: set[str] | None) -> Iterator[RawMessage]:
        for ts, _, cid, data in self._found:
            topic, msgtype, _, _ = self._channels[cid]
            if topics is None or topic in topics:
                yield topic, msgtype, ts, data


def open_mcap(target: Path) -> Source:
    try:
        return RosbagsSource(target)
    except Exception as exc:  # rosbags rejects files without footer/summary: try recovery
        return _RecoveredSource(target, exc)


def file_index(p: Path) -> tuple[int, str]:
    m = re.search(r"_(\d+)$", p.stem)
    return (int(m.group(1)) if m else -1, p.name)
