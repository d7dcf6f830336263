"""``bag info``: what ``ros2 bag info`` shows about a bag, as a dict and as text."""

from __future__ import annotations

import os
from collections.abc import Mapping
from datetime import datetime, timezone
from typing import Any

from ros_difftransfer.bags.reader import BagReader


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
    bag = BagReader(path, warn=False)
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
        "message_count": bag.message_count,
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
    topics = [
        f"Topic: {t['name']} | Type: {t['type']} | Count: {t['count']} | "
        f"Serialization Format: {t['serialization_format']}"
        for t in info["topics"]
    ]
    lines.append(f"{'Topic information:':<{pad}}" + ("\n" + " " * pad).join(topics))
    if info.get("problems"):
        lines.append(f"{'Problems:':<{pad}}" + ("\n" + " " * pad).join(info["problems"]))
    return "\n".join(lines)
