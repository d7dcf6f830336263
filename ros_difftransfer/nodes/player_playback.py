"""The player's playback mode: every recorded message republished as the raw CDR it was recorded as, on
its topic, at its recorded offset divided by the rate, with the QoS it was offered."""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ros_difftransfer.nodes.messages import interface_class
from ros_difftransfer.nodes.peers import PeerTimeout, ros_env_hint
from ros_difftransfer.nodes.player_execute import PlayerRos
from ros_difftransfer.views.playback import Playback, PlaybackError, PlaybackQos

#: Seconds the player waits at most, at the end, for reliable subscribers to acknowledge.
ACK_WAIT_S = 5.0


def message_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Name``; PlaybackError when it is not installed here."""
    if msgtype.split("/")[1:2] != ["msg"]:
        raise PlaybackError(f"cannot publish {msgtype!r}: not a ROS 2 message type 'pkg/msg/Name'")
    try:
        return interface_class(msgtype)
    except (ValueError, ImportError) as exc:
        raise PlaybackError(
            f"cannot publish {msgtype}: {exc}; build/install the {msgtype.split('/')[0]} package, "
            "or leave the topic out with --topics"
        ) from None


def qos_profile(qos: PlaybackQos) -> Any:
    """The rclpy QoSProfile of a :class:`~ros_difftransfer.views.playback.PlaybackQos`."""

    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if qos.keep_all else HistoryPolicy.KEEP_LAST,
        depth=qos.publisher_depth,
        reliability=ReliabilityPolicy.RELIABLE if qos.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if qos.transient_local else DurabilityPolicy.VOLATILE,
    )


def sleep_until(deadline: float, should_stop: Callable[[], bool] | None) -> bool:
    """Sleep until ``time.monotonic() >= deadline``; False when ``should_stop()`` turned true."""
    while True:
        if should_stop is not None and should_stop():
            return False
        left = deadline - time.monotonic()
        if left <= 0:
            return True
        time.sleep(min(left, 0.05))


def parse_remaps(values: Iterable[str]) -> dict[str, str]:
    """``FROM:=TO`` topic remappings (as ``ros2 bag play --remap``) as {bag topic: published name}."""
    out: dict[str, str] = {}
    for value in values:
        src, sep, dst = str(value).partition(":=")
        if not sep or not src.startswith("/") or not dst.startswith("/") or " " in dst:
            raise PlaybackError(
                f"--remap {value!r}: give FROM:=TO with absolute topic names, e.g. "
                "/difftransfer/joint_trajectory:=/arm_controller/joint_trajectory"
            )
        out[src] = dst
    return out


@dataclass(frozen=True)
class Pacing:
    """How a playback starts, goes and ends, besides its bag: how long it waits for
    ``wait_for_subscribers`` subscribers on every topic (``timeout``, s), its ``start_delay_s``,
    its ``remap`` ({bag topic: published name}), ``should_stop()`` to end it early and
    ``on_message(item)`` after each message."""

    timeout: float
    wait_for_subscribers: int
    start_delay_s: float
    remap: Mapping[str, str]
    should_stop: Callable[[], bool] | None
    on_message: Callable[[Any], None] | None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.timeout) and self.timeout > 0):
            raise PlaybackError(f"timeout must be > 0 seconds, got {self.timeout!r}")
        if self.wait_for_subscribers < 0 or self.start_delay_s < 0:
            raise PlaybackError("wait_for_subscribers and start_delay_s must be >= 0")


def republish(pb: Playback, pacing: Pacing, ros: PlayerRos, *, explicit: bool) -> dict[str, Any]:
    """Play ``pb`` on the player's node; ``explicit`` (the topics were named): a topic whose message
    class is not installed is an error rather than skipped. Returns what the player reports."""
    stop = pacing.should_stop
    unknown = sorted(set(pacing.remap) - set(pb.topics))
    if unknown:
        raise PlaybackError(
            f"--remap: {', '.join(unknown)} is not a played topic of {pb.info['path']} (played: {', '.join(pb.topics)})"
        )

    classes: dict[str, type] = {}
    skipped: dict[str, str] = {}
    for name, plan in pb.topics.items():
        try:
            classes[name] = message_class(plan.msgtype)
        except PlaybackError as exc:
            if explicit:
                raise
            skipped[name] = str(exc)
    if not classes:
        raise PlaybackError(
            f"{pb.info['path']}: none of its topics can be published here: " + "; ".join(skipped.values())
        )
    published = {name: 0 for name in classes}
    scheduled = 0
    interrupted = False
    lag = 0.0
    with ros.node() as (node, _executor):
        log = node.get_logger()
        for name, reason in skipped.items():
            log.warning(f"skipping {name}: {reason}")
        pubs = {
            name: node.create_publisher(classes[name], pacing.remap.get(name, name), qos_profile(pb.topics[name].qos))
            for name in classes
        }
        t_start = time.monotonic()
        try:
            if pacing.wait_for_subscribers > 0:
                deadline = t_start + pacing.timeout
                while True:
                    short = {
                        n: p.get_subscription_count()
                        for n, p in pubs.items()
                        if p.get_subscription_count() < pacing.wait_for_subscribers
                    }
                    if not short:
                        break
                    if time.monotonic() >= deadline:
                        raise PeerTimeout(
                            f"fewer than {pacing.wait_for_subscribers} subscriber(s) on "
                            + ", ".join(f"{n} ({c})" for n, c in short.items())
                            + f" after {pacing.timeout:g} s ({ros_env_hint()})"
                        )
                    if not sleep_until(time.monotonic() + 0.02, stop):
                        raise KeyboardInterrupt
            if pacing.start_delay_s > 0 and not sleep_until(time.monotonic() + pacing.start_delay_s, stop):
                raise KeyboardInterrupt
            t0 = time.monotonic()
            for item in pb:
                scheduled += 1
                pub = pubs.get(item.topic)
                if pub is None:
                    continue
                if not sleep_until(t0 + item.delay_s, stop):
                    raise KeyboardInterrupt
                lag = max(lag, time.monotonic() - t0 - item.delay_s)
                pub.publish(item.raw)
                published[item.topic] += 1
                if pacing.on_message is not None:
                    pacing.on_message(item)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            wall = time.monotonic() - t_start
            # Hand over what was sent before the process (or context) goes away.
            ack_deadline = time.monotonic() + ACK_WAIT_S
            for name, pub in pubs.items():
                if pb.topics[name].qos.reliable and published[name]:
                    left = max(0.0, ack_deadline - time.monotonic())
                    with contextlib.suppress(Exception):
                        pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
    per_pass = pb.messages_per_pass
    return {
        "bag": str(pb.bag),
        "mode": "play",
        "rate": pb.rate,
        "loop": pb.loop,
        "loops": scheduled // per_pass if per_pass else 0,
        "published": sum(published.values()),
        "topics": {
            name: {
                "type": pb.topics[name].msgtype,
                "published": published[name],
                "as": pacing.remap.get(name, name),
                "reliable": pb.topics[name].qos.reliable,
                "transient_local": pb.topics[name].qos.transient_local,
            }
            for name in classes
        },
        "skipped": skipped,
        "wall_s": round(wall, 3),
        "max_lag_s": round(lag, 4),
        "interrupted": interrupted,
    }
