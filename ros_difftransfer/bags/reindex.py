"""``bag reindex``: make a bag whose writer died whole again, as ``ros2 bag reindex`` does.

A recorder killed with SIGKILL leaves a .mcap without its summary and footer, and a
metadata.yaml that does not match it (or none). ``ros2 bag reindex`` rebuilds metadata.yaml
from the storage; rosbags, unlike rosbag2, cannot read an MCAP file without its footer, so
:func:`reindex` also rewrites the .mcap: every message of its complete records (what
:func:`~ros_difftransfer.bags.reader.scan_mcap` finds), with the recorded schemas, type hashes
and offered QoS profiles, in a new file with summary and footer, then a metadata.yaml that
agrees with it. The original file is kept beside it as ``<name>.orig`` (ignored by readers,
which follow metadata.yaml). The new bag is written in a folder inside the bag first, and
only then moved into place, so a reindex that fails halfway leaves the bag as it was.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from rosbags.rosbag2 import Reader

from ros_difftransfer.bags.errors import BagError, BagNotFoundError
from ros_difftransfer.bags.reader import BagReader
from ros_difftransfer.bags.sources import channel_qos, scan_mcap
from ros_difftransfer.bags.writer import RawBagWriter

#: Where the new bag is built, inside the bag directory (removed when done).
WORK_DIR = ".reindex"

__all__ = ["ReindexResult", "reindex"]


@dataclass
class ReindexResult:
    """What :func:`reindex` did to a bag."""

    path: Path
    changed: bool  # False: the bag was already whole, nothing was written
    message_count: int
    counts: dict[str, int] = field(default_factory=dict)
    dropped_bytes: int = 0  # the incomplete record at the end of the old file
    backup: Path | None = None  # the old .mcap, kept

    def describe(self) -> str:
        """One line for the CLI."""
        topics = ", ".join(f"{t} {n}" for t, n in self.counts.items()) or "no topics"
        if not self.changed:
            return f"{self.path}: already whole ({self.message_count} messages: {topics}); nothing to do"
        return (
            f"{self.path}: reindexed, {self.message_count} messages ({topics}); metadata.yaml rebuilt, "
            f"{self.dropped_bytes} bytes of an incomplete last record dropped; the old file is kept as "
            f"{self.backup.name if self.backup else '-'}"
        )


def _bag_dir(path: Path) -> Path:
    if not path.exists():
        raise BagNotFoundError(f"{path}: no such bag (expected a rosbag2 directory)")
    if path.is_file() and path.suffix == ".mcap":
        return path.parent
    if not path.is_dir():
        raise BagError(f"{path}: not a bag directory (nor an .mcap file in one)")
    return path


def _is_whole(bag: Path) -> tuple[bool, dict[str, int]]:
    """Whether rosbags' own reader reads the bag and it agrees with metadata.yaml."""

    try:
        reader = BagReader(bag, warn=False)
        if not reader.complete or reader.problems:
            return False, {}
        with Reader(bag) as r:
            counts = {c.topic: c.msgcount for c in r.connections}
            if r.message_count != reader.message_count:
                return False, {}
        return True, counts
    except Exception:  # noqa: BLE001 - anything unreadable is what reindex is for
        return False, {}


def _custom_data(bag: Path) -> dict[str, str]:
    """The custom_data of the bag's metadata.yaml, if it has a readable one (the writer wrote it at open)."""
    try:
        info = yaml.safe_load((bag / "metadata.yaml").read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
        return {str(k): str(v) for k, v in (info.get("custom_data") or {}).items()}
    except Exception:  # noqa: BLE001 - none, or unreadable: the rebuilt bag has none
        return {}


def _backup_name(path: Path) -> Path:
    candidate = path.with_name(path.name + ".orig")
    n = 1
    while os.path.lexists(candidate):
        candidate = path.with_name(f"{path.name}.orig{n}")
        n += 1
    return candidate


def reindex(path: str | os.PathLike[str]) -> ReindexResult:
    """Rebuild a bag of one .mcap file whose writer died; see the module docstring.

    A bag that rosbags already reads, in agreement with its metadata.yaml, is left untouched
    (``changed`` False). Raises BagNotFoundError for a missing path, BagError for a directory
    that holds no .mcap, several (split bags are not handled), or a file that is not MCAP."""
    bag = _bag_dir(Path(path))
    whole, counts = _is_whole(bag)
    if whole:
        return ReindexResult(bag, False, sum(counts.values()), counts)
    files = sorted(p for p in bag.glob("*.mcap") if p.is_file())
    if not files:
        raise BagError(f"{bag}: no .mcap file in the bag directory: nothing to reindex")
    if len(files) > 1:
        raise BagError(
            f"{bag}: {len(files)} .mcap files ({', '.join(p.name for p in files)}); reindex handles bags of one file"
        )
    scan = scan_mcap(files[0])
    work = bag / WORK_DIR
    if os.path.lexists(work):
        shutil.rmtree(work)  # left by a reindex that failed: its own, never data
    target = work / bag.name
    work.mkdir()
    try:
        topics: dict[int, str] = {}
        writer = RawBagWriter(target, custom_data=_custom_data(bag))
        writer.open()
        for cid, channel in sorted(scan.channels.items()):
            schema = scan.schemas.get(channel.schema_id)
            if schema is None:
                raise BagError(f"{files[0]}: channel {channel.topic} has no schema record")
            rihs01 = channel.metadata.get("topic_type_hash") or None
            text = schema.data.decode("utf-8")
            writer.add_topic(channel.topic, schema.name, qos=channel_qos(channel), msgdef=text, rihs01=rihs01)
            topics[cid] = channel.topic
        for ts, _, cid, data in scan.messages:
            writer.write(topics[cid], ts, data)
        writer.close()
        counts = dict(writer.counts)
        backup = _backup_name(files[0])
        files[0].replace(backup)
        (target / f"{bag.name}_0.mcap").replace(bag / f"{bag.name}_0.mcap")
        (target / "metadata.yaml").replace(bag / "metadata.yaml")
    except (ValueError, KeyError, UnicodeDecodeError) as exc:
        raise BagError(f"{bag}: cannot rebuild the bag: {exc}") from exc
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return ReindexResult(bag, True, sum(counts.values()), counts, scan.size - scan.end, backup)
