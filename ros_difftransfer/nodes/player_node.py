"""The bag player ``difftransfer_player``: republish a bag, or execute its actions in the sim node.

Two modes, both usable from the CLI (:func:`play`) and as a process (:func:`main`,
console script ``difftransfer-player``):

- playback (default): every recorded message is republished as the raw CDR it was recorded as
  (``publisher.publish(bytes)``) on its topic, at its recorded offset from the bag's start
  divided by ``rate``; ``loop`` repeats the bag; ``topics`` selects topics by name. Timing,
  selection and QoS come from :mod:`ros_difftransfer.views.playback` (latched topics are republished
  transient_local, best-effort ones best effort). Before it exits the player waits (bounded) until
  reliable subscribers acknowledged what it sent.
- ``execute``: the bag's action sequence (its final actions for a result bag, the demonstration
  for a demo bag) goes to the sim node's ``~/rollout`` with ``publish_joint_states``; the sim
  node publishes the C-engine replay as sensor_msgs/JointState on ``joint_states``. The player
  reports d and success of that replay (from the last JointState: the object joint, in the
  task's unit, the engine that ``difftransfer verify`` uses) and the MJX rollout's d from the
  service's response. A sim node that is missing or silent gives a PeerTimeout naming it.

The player's node lives in a private rclpy context without signal handlers, so :func:`play` can
be called from any program; Ctrl-C ends a playback early (``interrupted`` in the result).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args

from ros_difftransfer.bags import TOPIC_ACTIONS, BagError
from ros_difftransfer.nodes.convert import interface_class
from ros_difftransfer.nodes.peers import PeerError, PeerTimeout, ros_env_hint
from ros_difftransfer.nodes.player_execute import DEFAULT_SIM, execute_via_ros, player_ros
from ros_difftransfer.views.playback import Playback, PlaybackError, PlaybackQos

#: Seconds the player waits at most, at the end, for reliable subscribers to acknowledge.
ACK_WAIT_S = 5.0

__all__ = ["execute_via_ros", "main", "message_class", "play", "qos_profile"]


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


def _sleep_until(deadline: float, should_stop: Callable[[], bool] | None) -> bool:
    """Sleep until ``time.monotonic() >= deadline``; False when ``should_stop()`` turned true."""
    while True:
        if should_stop is not None and should_stop():
            return False
        left = deadline - time.monotonic()
        if left <= 0:
            return True
        time.sleep(min(left, 0.05))


# --------------------------------------------------------------------------- playback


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


def _playback(
    pb: Playback,
    *,
    explicit: bool,
    timeout: float,
    wait_for_subscribers: int,
    start_delay_s: float,
    ros_args: Sequence[str] | None,
    domain_id: int | None,
    should_stop: Callable[[], bool] | None,
    on_message: Callable[[Any], None] | None,
    remap: Mapping[str, str],
) -> dict[str, Any]:

    unknown = sorted(set(remap) - set(pb.topics))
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
    with player_ros(ros_args, domain_id) as (node, _executor):
        log = node.get_logger()
        for name, reason in skipped.items():
            log.warning(f"skipping {name}: {reason}")
        pubs = {
            name: node.create_publisher(classes[name], remap.get(name, name), qos_profile(pb.topics[name].qos))
            for name in classes
        }
        t_start = time.monotonic()
        try:
            if wait_for_subscribers > 0:
                deadline = t_start + timeout
                while True:
                    short = {
                        n: p.get_subscription_count()
                        for n, p in pubs.items()
                        if p.get_subscription_count() < wait_for_subscribers
                    }
                    if not short:
                        break
                    if time.monotonic() >= deadline:
                        raise PeerTimeout(
                            f"fewer than {wait_for_subscribers} subscriber(s) on "
                            + ", ".join(f"{n} ({c})" for n, c in short.items())
                            + f" after {timeout:g} s ({ros_env_hint()})"
                        )
                    if not _sleep_until(time.monotonic() + 0.02, should_stop):
                        raise KeyboardInterrupt
            if start_delay_s > 0 and not _sleep_until(time.monotonic() + start_delay_s, should_stop):
                raise KeyboardInterrupt
            t0 = time.monotonic()
            for item in pb:
                scheduled += 1
                pub = pubs.get(item.topic)
                if pub is None:
                    continue
                if not _sleep_until(t0 + item.delay_s, should_stop):
                    raise KeyboardInterrupt
                lag = max(lag, time.monotonic() - t0 - item.delay_s)
                pub.publish(item.raw)
                published[item.topic] += 1
                if on_message is not None:
                    on_message(item)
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
                "as": remap.get(name, name),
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


# --------------------------------------------------------------------------- execute


# --------------------------------------------------------------------------- entry points


def play(
    bag: str | os.PathLike[str],
    rate: float = 1.0,
    loop: bool = False,
    topics: Iterable[str] | None = None,
    execute: bool = False,
    timeout: float = 120.0,
    *,
    max_loops: int | None = None,
    wait_for_subscribers: int = 0,
    start_delay_s: float = 0.0,
    peer_wait: float = 10.0,
    sim: str = DEFAULT_SIM,
    actions_topic: str = TOPIC_ACTIONS,
    ros_args: Sequence[str] | None = None,
    domain_id: int | None = None,
    should_stop: Callable[[], bool] | None = None,
    on_message: Callable[[Any], None] | None = None,
    remap: Iterable[str] = (),
) -> dict[str, Any]:
    """``difftransfer bag play``: republish ``bag`` (or, with ``execute``, run its actions in the sim node).

    Playback: ``rate`` (> 0) scales the recorded timing (2 = twice as fast), ``loop`` repeats
    (``max_loops`` passes; None: until Ctrl-C or ``should_stop()``), ``topics`` selects topic
    names (None: every topic whose message class is installed; the others are skipped and listed).
    ``wait_for_subscribers`` N > 0 first waits, up to ``timeout`` s, until every played topic has N
    matched subscribers; ``start_delay_s`` waits before the first message; ``remap`` (``FROM:=TO``
    each) publishes bag topic FROM under name TO, e.g. a result's JointTrajectory to a
    controller's ``~/joint_trajectory``. Returns a dict: mode
    ``play``, ``published`` (total), per-topic counts, ``loops``, ``wall_s``, ``interrupted``.

    Execute: see :func:`execute_via_ros` (``timeout`` bounds the sim node's answer, ``peer_wait``
    its discovery); ``rate``/``loop``/``topics`` do not apply. Returns mode ``execute``, ``distance``
    and ``success`` of the C-engine replay, ``distance_mjx``, ``success_mjx``.

    Raises PlaybackError (a ValueError and BagError) for bad arguments or an empty bag, BagError
    for an unreadable bag, PeerTimeout/PeerError (RuntimeError) for peers.
    """
    if execute:
        if loop or topics is not None or float(rate) != 1.0 or list(remap):
            raise PlaybackError(
                "--execute sends the bag's action sequence to the sim node; "
                "--rate, --loop, --topics and --remap apply to playback only"
            )
        return execute_via_ros(
            bag,
            timeout=timeout,
            peer_wait=peer_wait,
            sim=sim,
            actions_topic=actions_topic,
            ros_args=ros_args,
            domain_id=domain_id,
        )
    if not (math.isfinite(float(timeout)) and timeout > 0):
        raise PlaybackError(f"timeout must be > 0 seconds, got {timeout!r}")
    if int(wait_for_subscribers) < 0 or float(start_delay_s) < 0:
        raise PlaybackError("wait_for_subscribers and start_delay_s must be >= 0")
    remaps = parse_remaps(remap)
    pb = Playback(bag, rate, loop, topics, max_loops=max_loops)
    return _playback(
        pb,
        explicit=topics is not None,
        timeout=float(timeout),
        wait_for_subscribers=int(wait_for_subscribers),
        start_delay_s=float(start_delay_s),
        ros_args=ros_args,
        domain_id=domain_id,
        should_stop=should_stop,
        on_message=on_message,
        remap=remaps,
    )


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="difftransfer-player", description=__doc__.splitlines()[0])
    p.add_argument("bag", help="a rosbag2 bag directory (or its .mcap file)")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (2: twice as fast)")
    p.add_argument("--loop", action="store_true", help="repeat the bag until interrupted")
    p.add_argument("--max-loops", type=int, default=None, help="with --loop: stop after this many passes")
    p.add_argument("--topics", nargs="+", default=None, metavar="TOPIC", help="play only these topics")
    p.add_argument(
        "--remap",
        nargs="+",
        default=[],
        metavar="FROM:=TO",
        help="publish bag topic FROM as TO (e.g. /difftransfer/joint_trajectory:=/arm_controller/joint_trajectory)",
    )
    p.add_argument(
        "--execute", action="store_true", help="send the bag's action sequence to the sim node and report d and success"
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=120.0,
        help="seconds to wait for the sim node's answer (--execute) or for subscribers",
    )
    p.add_argument("--peer-wait", type=float, default=10.0, help="seconds for the sim node to appear (--execute)")
    p.add_argument("--sim", default=DEFAULT_SIM, help="the sim node's name (--execute)")
    p.add_argument(
        "--wait-subscribers",
        type=int,
        default=0,
        metavar="N",
        help="wait until every played topic has N subscribers before starting",
    )
    p.add_argument("--start-delay", type=float, default=0.0, help="seconds to wait before the first message")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    return p


def format_result(out: dict[str, Any]) -> str:
    if out["mode"] == "execute":
        return (
            f"{out['task']}: d = {out['distance']:.4g} {out['distance_unit']} (C-engine replay by the sim node), "
            f"success {out['success']}; MJX d = {out['distance_mjx']:.4g} {out['distance_unit']}; "
            f"{out['joint_states']} joint states published"
            + ("" if out["scene_matches"] else "  (warning: the scene file changed since this bag was written)")
        )
    lines = [
        f"played {out['published']} messages from {out['bag']} at rate {out['rate']:g}"
        + (f", {out['loops']} loop(s)" if out["loop"] else "")
        + f" in {out['wall_s']:.2f} s"
        + (" (interrupted)" if out["interrupted"] else "")
    ]
    lines += [
        f"  {name}{'' if t.get('as', name) == name else ' as ' + t['as']}  {t['type']}  {t['published']}"
        for name, t in out["topics"].items()
    ]
    lines += [f"  skipped {name}: {why}" for name, why in out["skipped"].items()]
    return "\n".join(lines)


def _interrupt(_signum: int, _frame: Any) -> None:
    raise KeyboardInterrupt  # SIGTERM ends a playback as Ctrl-C does (acknowledged, reported)


def main(args: list[str] | None = None) -> int:
    """Console script ``difftransfer-player BAG [--rate R] [--loop] [--topics ...] [--execute] [--ros-args ...]``.

    ``args`` is a full argv (program name first), as ``sys.argv``. Exit status: 0 when played
    (or executed with success), 1 when the executed actions fail the task, 2 for a user error,
    3 when a peer is missing or fails."""

    argv = list(sys.argv if args is None else args)
    ros_args: list[str] = []
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        ros_args = argv[i:]
    parser = build_parser()
    ns = parser.parse_args(remove_ros_args(argv)[1:])
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        out = play(
            ns.bag,
            ns.rate,
            ns.loop,
            ns.topics,
            ns.execute,
            ns.timeout,
            max_loops=ns.max_loops,
            wait_for_subscribers=ns.wait_subscribers,
            start_delay_s=ns.start_delay,
            peer_wait=ns.peer_wait,
            sim=ns.sim,
            ros_args=ros_args or None,
            remap=ns.remap,
        )
    except (PlaybackError, ValueError, FileNotFoundError) as exc:
        print(f"difftransfer-player: error: {exc}", file=sys.stderr)
        return 2
    except (PeerError, BagError) as exc:
        print(f"difftransfer-player: error: {exc}", file=sys.stderr)
        return 3 if isinstance(exc, PeerError) else 2
    except KeyboardInterrupt:
        print("difftransfer-player: interrupted", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(json.dumps(out) if ns.json else format_result(out), flush=True)
    if out["mode"] == "execute":
        return 0 if out["success"] else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
