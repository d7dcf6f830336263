"""The bag recorder ``difftransfer_recorder``: record chosen topics, as raw CDR, into a new bag.

Console script ``difftransfer-recorder [TOPIC ...] -o OUTPUT [--ros-args ...]``; the same as
parameters: ``topics`` (string list; names are resolved in the node's namespace), ``output``
(a new bag directory; an existing path is refused, never overwritten), ``poll_period_s``
(how often the graph is checked for topics that have no publisher yet), ``flush_period_s``
(how long a received message may wait in memory before it is written to the disk).

A topic is subscribed once a publisher of it appears: its type comes from the graph, and the
subscription's QoS matches the publishers (reliable unless one is best effort; transient_local
when every publisher is latched, so that their history is recorded too). Messages are taken with
``raw=True`` (the exact wire CDR, as ``ros2 bag record`` stores it) and written by
:class:`ros_difftransfer.bags.RawBagWriter` with the receive time, the publishers' offered QoS
profiles, the ros2msg definition and the RIHS01 type hash. On SIGINT or SIGTERM the recorder
first takes what its subscriptions still hold, then closes the bag (MCAP summary, footer,
metadata.yaml); a context shutdown closes it too.

Crash safety: metadata.yaml is written when the bag is opened, and the pending MCAP chunk is
flushed to the disk at least every ``flush_period_s`` (a timer, and the writer itself when
messages keep coming), so a recorder killed with SIGKILL loses at most about that much. Such a
bag is read up to its last complete chunk by :mod:`ros_difftransfer.bags`, and
``difftransfer bag reindex`` makes it whole for any reader (rosbags included). A message that
cannot be written is logged and counted, never the end of the recording.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import threading
import time
from pathlib import Path
from typing import Any

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from ros_difftransfer.bags import BagError, RawBagWriter
from ros_difftransfer.nodes import entry
from ros_difftransfer.nodes.lifetime import die_with_parent, run_node
from ros_difftransfer.nodes.messages import interface_class
from ros_difftransfer.nodes.parameters import declare
from ros_difftransfer.nodes.spec import RECORDER

#: Subscription history: enough for bursts (a whole replay) and for latched publishers' history.
SUBSCRIPTION_DEPTH = 1000

PARAMETERS = {
    "topics": ([], "topic names to record (relative names resolve in this node's namespace)"),
    "output": ("", "the bag directory to create (refused if it exists)"),
    "poll_period_s": (0.5, "seconds between looks at the graph for topics not yet subscribed"),
    "flush_period_s": (
        0.5,
        "longest time, s, a received message waits in memory before it is flushed to the disk "
        "(what a killed recorder can lose)",
    ),
}

__all__ = ["RecorderNode", "main", "offered_qos", "subscription_qos"]


def _qos_time(duration: Any) -> Any:

    sec, nsec = divmod(int(duration.nanoseconds), 1_000_000_000)
    return QosTime(sec, nsec)


def offered_qos(profile: Any) -> Any:
    """A publisher's rclpy QoSProfile (from the graph) as a rosbags ``Qos`` for the bag's metadata.

    Recorded as the graph reports it, as ``ros2 bag record`` does."""

    def enum(cls: Any, value: Any) -> Any:
        try:
            return cls(int(value))
        except ValueError:
            return cls.UNKNOWN

    return Qos(
        enum(QosHistory, profile.history),
        int(profile.depth),
        enum(QosReliability, profile.reliability),
        enum(QosDurability, profile.durability),
        _qos_time(profile.deadline),
        _qos_time(profile.lifespan),
        enum(QosLiveliness, profile.liveliness),
        _qos_time(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


def subscription_qos(profiles: list[Any]) -> Any:
    """The recorder's QoS for a topic whose publishers offer ``profiles`` (rclpy QoSProfiles)."""

    reliable = bool(profiles) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    latched = bool(profiles) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=SUBSCRIPTION_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def _find_msg_file(msgtype: str) -> Path | None:
    """The installed ``share/<pkg>/msg/<Name>.msg`` of a type (AMENT_PREFIX_PATH, then this prefix)."""
    pkg, _, name = msgtype.split("/")
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    for prefix in prefixes:
        path = Path(prefix) / "share" / pkg / "msg" / f"{name}.msg"
        if path.is_file():
            return path
    return None


def _add_topic(writer: RawBagWriter, topic: str, msgtype: str, profiles: list[Any]) -> None:
    """Declare ``topic`` in the bag with the publishers' offered QoS profiles; a type the
    bag's typestore does not know is read from its installed ``.msg`` file."""
    try:
        writer.add_topic(topic, msgtype, qos=profiles)
    except ValueError as exc:
        path = _find_msg_file(msgtype) if "unknown message type" in str(exc) else None
        if path is None:
            raise
        writer.add_topic(topic, msgtype, qos=profiles, msgdef=path.read_text(encoding="utf-8"))


class RecorderNode(Node):
    """Records the ``topics`` parameter's topics into the ``output`` bag (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(RECORDER.name, **kwargs)
        values = {name: declare(self, name, default, text) for name, (default, text) in PARAMETERS.items()}
        wanted = [t for t in (str(v).strip() for v in values["topics"]) if t]
        if not wanted:
            raise ValueError(
                "no topics to record: pass topic names (difftransfer-recorder TOPIC ... -o BAG) "
                "or set the parameter `topics`"
            )
        self.wanted = list(dict.fromkeys(self.resolve_topic_name(t) for t in wanted))
        output = str(values["output"] or "").strip()
        if not output:
            raise ValueError("no output bag: pass -o BAG or set the parameter `output` to a new directory")
        period = float(values["poll_period_s"])
        if not period > 0:
            raise ValueError(f"poll_period_s must be > 0, got {period}")
        flush_period = float(values["flush_period_s"])
        if not flush_period > 0:
            raise ValueError(f"flush_period_s must be > 0, got {flush_period}")
        self.output = Path(output)
        self._lock = threading.Lock()
        self._subs: dict[str, Any] = {}
        self._failed: dict[str, str] = {}
        self._last_ns = 0
        self._final_counts: dict[str, int] = {}
        self.dropped = 0  # messages that could not be written
        self._timer: Any = None
        self.writer: RawBagWriter | None = RawBagWriter(
            self.output, custom_data={"ros_difftransfer.kind": "recording"}, flush_period_s=flush_period
        )
        self.writer.open()  # claims the path now (FileExistsError for an existing one), writes metadata.yaml
        try:
            self.get_logger().info(f"recording {', '.join(self.wanted)} to {self.output}")
            self._discover()
            self._timer = self.create_timer(period, self._discover)
            self.create_timer(flush_period / 2, self._flush)
        except BaseException:
            self.close()  # nobody else can: the node was never built
            raise

    # ------------------------------------------------------------------ discovery

    def _discover(self) -> None:
        try:
            self._subscribe_new()
        except Exception as exc:  # noqa: BLE001 - tried again at the next period
            self.get_logger().error(f"looking for topics failed: {type(exc).__name__}: {exc}")

    def _subscribe_new(self) -> None:
        pending = [t for t in self.wanted if t not in self._subs]
        if not pending:
            if self._timer is not None:
                self._timer.cancel()
            return
        types = dict(self.get_topic_names_and_types())
        for topic in pending:
            if topic not in types:
                continue
            infos = [i for i in self.get_publishers_info_by_topic(topic)]
            if not infos:
                continue
            names = sorted({i.topic_type for i in infos})
            try:
                if len(names) != 1:
                    raise ValueError(f"its publishers disagree on the type ({', '.join(names)})")
                msgtype = names[0]
                try:
                    cls = interface_class(msgtype)
                except ImportError as exc:
                    raise ValueError(str(exc)) from None
                profiles = [i.qos_profile for i in infos]
                with self._lock:
                    if self.writer is None:
                        return
                    _add_topic(self.writer, topic, msgtype, [offered_qos(p) for p in profiles])
                qos = subscription_qos(profiles)
                self._subs[topic] = self.create_subscription(
                    cls, topic, functools.partial(self._on_message, topic), qos, raw=True
                )
            except (ValueError, BagError) as exc:
                if self._failed.get(topic) != str(exc):
                    self._failed[topic] = str(exc)
                    self.get_logger().error(f"cannot record {topic}: {exc}")
                continue
            self._failed.pop(topic, None)
            self.get_logger().info(
                f"subscribed to {topic} [{msgtype}] ({qos.reliability.name.lower()}, {qos.durability.name.lower()})"
            )

    # ------------------------------------------------------------------ recording

    def _on_message(self, topic: str, raw: bytes) -> None:
        try:
            with self._lock:
                if self.writer is None:
                    return
                # Receive time, kept non-decreasing so that the bag is written in time order.
                ts = max(time.time_ns(), self._last_ns)
                self._last_ns = ts
                self.writer.write(topic, ts, raw)
        except Exception as exc:  # noqa: BLE001 - one lost message, not the recording
            self.dropped += 1
            if self.dropped in (1, 10, 100) or self.dropped % 1000 == 0:
                self.get_logger().error(
                    f"{self.dropped} message(s) could not be written; the last on {topic}: {type(exc).__name__}: {exc}"
                )

    def _flush(self) -> None:
        """Put what was received on disk once it has waited half a flush period (timer)."""
        try:
            with self._lock:
                writer = self.writer
                waited = writer.unflushed_s if writer is not None else None
                if writer is not None and waited is not None and waited >= writer.flush_period_s / 2:
                    writer.flush()
        except Exception as exc:  # noqa: BLE001 - tried again at the next period
            self.get_logger().error(f"flushing the bag failed: {type(exc).__name__}: {exc}")

    def drain(self, executor: Any, quiet_s: float = 0.2, limit_s: float = 3.0) -> None:
        """Take the messages the subscriptions still hold (until none came for ``quiet_s``)."""
        deadline = time.monotonic() + limit_s
        last, quiet_since = -1, time.monotonic()
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)
            total = sum(self.counts.values())
            if total != last:
                last, quiet_since = total, time.monotonic()
            elif time.monotonic() - quiet_since >= quiet_s:
                break

    @property
    def counts(self) -> dict[str, int]:
        return dict(self.writer.counts) if self.writer is not None else dict(self._final_counts)

    def close(self) -> Path | None:
        """Finalize the bag (idempotent); called by :func:`run` (or lifetime.spin) after the executor stopped."""
        with self._lock:
            writer, self.writer = self.writer, None
        if writer is None:
            return None
        self._final_counts = dict(writer.counts)
        path = writer.close()
        total = sum(self._final_counts.values())
        text = f"closed {path}: {total} messages (" + ", ".join(f"{t} {n}" for t, n in self._final_counts.items()) + ")"
        missing = [t for t in self.wanted if t not in self._final_counts]
        if missing:
            text += f"; never published: {', '.join(missing)}"
        if self.dropped:
            text += f"; {self.dropped} message(s) could not be written"
        # After SIGINT/SIGTERM the context is gone and the logger cannot reach rosout: plain stderr.
        print(f"[INFO] [{time.time():.9f}] [{self.get_name()}]: {text}", file=sys.stderr, flush=True)
        return path


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="difftransfer-recorder", description=__doc__.splitlines()[0])
    p.add_argument("topics", nargs="*", help="topics to record (or the parameter `topics`)")
    p.add_argument("-o", "--output", default=None, help="the bag directory to create (or the parameter `output`)")
    return p


def run(
    overrides: list[Parameter] | None = None, args: list[str] | None = None, stop: threading.Event | None = None
) -> int:
    """Run a RecorderNode until SIGINT/SIGTERM (or ``stop``), then drain and close its bag.

    The signals set a flag (:func:`entry.catch`), as for lifetime.spin; then the executor takes
    what the subscriptions already hold (messages the publishers saw acknowledged) before the
    bag is closed and the context shut down. Returns 0, or 1 when the node could not start."""

    if not die_with_parent():
        return 1
    stop = stop or entry.catch()

    def serve(node: RecorderNode) -> None:
        try:
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            try:
                while not stop.is_set():
                    executor.spin_once(timeout_sec=0.1)
                node.drain(executor)
            finally:
                executor.shutdown(timeout_sec=1.0)
        finally:
            node.close()  # what was recorded, also after a context shutdown

    return run_node(lambda: RecorderNode(parameter_overrides=list(overrides or [])), serve, args, RECORDER.name)


def main(args: list[str] | None = None) -> int:
    """Console script ``difftransfer-recorder``; ``args`` is a full argv (program name first).

    Exit status 0 after SIGINT/SIGTERM with the bag closed, 1 when it could not start
    (existing output, no topics)."""

    argv = list(sys.argv if args is None else args)
    ns = build_parser().parse_args(remove_ros_args(argv)[1:])
    overrides = []
    if ns.topics:
        overrides.append(Parameter("topics", Parameter.Type.STRING_ARRAY, list(ns.topics)))
    if ns.output:
        overrides.append(Parameter("output", Parameter.Type.STRING, str(ns.output)))
    return run(overrides, argv)


if __name__ == "__main__":
    sys.exit(main())
