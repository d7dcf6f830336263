"""Bag playback without ROS: when each recorded message is due, with which QoS, and a local replay.

The player node (:mod:`ros_difftransfer.nodes.player_node`) only publishes; everything it
decides is here, pure Python on top of :mod:`ros_difftransfer.bags` (no rclpy), so that it is
tested without DDS:

- :class:`Playback` (and :func:`schedule`): the messages of a bag as
  ``(delay_s, topic, msgtype, raw)``, ``delay_s`` seconds after the start of playback.
  A message recorded at ``t`` is due at ``(t - bag start) / rate``; the bag start is its first
  message over *all* topics (as ``ros2 bag play``), so a topic filter keeps the recorded offsets.
  ``loop`` repeats the bag every ``max(duration / rate, MIN_LOOP_PERIOD_S)`` seconds: the first
  message of a pass is due when the last of the previous one was, as ``ros2 bag play --loop``
  restarts at once (the minimum keeps a bag of one instant from flooding the graph).
- :func:`playback_qos`: the publisher QoS that matches the recorded ``offered_qos_profiles``
  (the rules of rosbag2's player: reliable only if every recorded publisher was, latched
  (transient_local) only if every one was).
- :func:`execute_bag`: the no-ROS counterpart of ``--execute``: the bag's action sequence
  replayed in C MuJoCo (:func:`ros_difftransfer.engine.replay.replay`), with d and success.

Errors: :class:`PlaybackError` (a :class:`~ros_difftransfer.bags.BagError` and a ValueError)
for a bad rate or loop count, an unknown topic, an empty bag or selection; bags that cannot be
read raise :class:`~ros_difftransfer.bags.BagError`; a truncated bag plays up to its last
complete record (``BagTruncatedWarning``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

from ros_difftransfer.bags import (
    TOPIC_ACTIONS,
    BagError,
    bag_info,
    iter_raw_messages,
    read_actions,
    read_summary,
    topic_qos,
)
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.engine.scene import scene_facts
from ros_difftransfer.tasks import get_task

__all__ = [
    "DEFAULT_DEPTH",
    "MIN_LOOP_PERIOD_S",
    "Playback",
    "PlaybackError",
    "PlaybackQos",
    "Scheduled",
    "TopicPlan",
    "execute_bag",
    "normalize_topics",
    "playback_qos",
    "schedule",
]

#: A looped bag restarts at most this often (a bag whose messages share one instant).
MIN_LOOP_PERIOD_S = 0.1
#: Keep-last depth of a topic recorded without a usable depth (rosbag2's default).
DEFAULT_DEPTH = 10
#: Volatile topics are republished with at least this history, so that a burst (a high rate)
#: is not overwritten in the writer before reliable delivery catches up.
VOLATILE_MIN_DEPTH = 1000

# QoS policy values as rosbags (and rmw) number them.
_KEEP_ALL = 2
_RELIABLE, _BEST_EFFORT = 1, 2
_TRANSIENT_LOCAL = 1
_SYSTEM_DEFAULT = 0


class PlaybackError(BagError, ValueError):
    """A playback request that cannot be served: bad rate, unknown topic, nothing to play.

    Both a BagError (the project's bag errors) and a ValueError (the CLI's user errors)."""


class Scheduled(NamedTuple):
    """One message of a playback: publish ``raw`` on ``topic`` ``delay_s`` after the start."""

    delay_s: float
    topic: str
    msgtype: str
    raw: bytes


@dataclass(frozen=True)
class PlaybackQos:
    """The publisher QoS of one topic, as plain values (the player turns it into rclpy's)."""

    reliable: bool = True
    transient_local: bool = False
    depth: int = DEFAULT_DEPTH
    keep_all: bool = False

    @property
    def publisher_depth(self) -> int:
        """History depth for the republishing publisher.

        Latched topics keep the recorded depth (what a late subscriber gets); volatile ones get
        at least VOLATILE_MIN_DEPTH so that fast playback is not dropped in the writer."""
        return self.depth if self.transient_local else max(self.depth, VOLATILE_MIN_DEPTH)


@dataclass(frozen=True)
class TopicPlan:
    """A topic that a playback publishes: its type, message count and QoS."""

    name: str
    msgtype: str
    count: int
    qos: PlaybackQos


def _policy(qos: Any, name: str) -> int:
    value = getattr(qos, name)
    return int(getattr(value, "value", value))


def playback_qos(profiles: Sequence[Any]) -> PlaybackQos:
    """The QoS to republish a topic with, from its recorded offered QoS profiles.

    ``profiles`` are rosbags ``Qos`` objects (one per publisher seen while recording; anything
    with ``history``, ``depth``, ``reliability`` and ``durability`` attributes works). As
    rosbag2's player: reliable unless some publisher was best effort, transient_local only if
    every publisher was; depth the largest recorded keep-last depth (DEFAULT_DEPTH when none is
    known: ``ros2 bag record`` stores depth 0, history unknown, from the graph).
    """
    profiles = list(profiles)
    if not profiles:
        return PlaybackQos()
    reliable = all(_policy(p, "reliability") in (_RELIABLE, _SYSTEM_DEFAULT) for p in profiles)
    latched = all(_policy(p, "durability") == _TRANSIENT_LOCAL for p in profiles)
    keep_all = any(_policy(p, "history") == _KEEP_ALL for p in profiles)
    depths = [int(p.depth) for p in profiles if int(p.depth) > 0]
    return PlaybackQos(
        reliable=reliable, transient_local=latched, depth=max(depths) if depths else DEFAULT_DEPTH, keep_all=keep_all
    )


def normalize_topics(topics: Iterable[str] | str | None) -> list[str] | None:
    """Topic names as absolute names (``joint_states`` -> ``/joint_states``), duplicates removed.

    ``None`` means every topic; a single string is one topic; an empty selection is an error."""
    if topics is None:
        return None
    if isinstance(topics, (str, bytes)):
        topics = [topics]  # type: ignore[list-item]
    out: list[str] = []
    for t in topics:
        if not isinstance(t, str) or not t.strip().strip("/"):
            raise PlaybackError(f"bad topic name {t!r}: expected a name like /joint_states")
        name = "/" + t.strip().lstrip("/")
        if name not in out:
            out.append(name)
    if not out:
        raise PlaybackError("no topics selected: pass at least one topic name, or none to play all")
    return out


def _check_rate(rate: Any) -> float:
    try:
        value = float(rate)
    except (TypeError, ValueError):
        raise PlaybackError(f"rate must be a number > 0, got {rate!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise PlaybackError(f"rate must be a finite number > 0 (1 = recorded speed), got {rate!r}")
    return value


class Playback:
    """The playback of one bag: validated at construction, iterated for its schedule.

    ``topics`` selects topics by name (None: all); ``loop`` repeats the bag, ``max_loops``
    times (None: forever). Iterating yields :class:`Scheduled` items with non-decreasing
    ``delay_s``; each pass reads the bag again (nothing is held in memory).
    Raises PlaybackError for a bad ``rate``/``max_loops``, a topic not in the bag, or a bag or
    selection without messages; BagNotFoundError/BagError for a missing or unreadable bag.
    """

    def __init__(
        self,
        bag: str | os.PathLike[str],
        rate: float = 1.0,
        loop: bool = False,
        topics: Iterable[str] | str | None = None,
        *,
        max_loops: int | None = None,
    ) -> None:
        self.bag = bag
        self.rate = _check_rate(rate)
        self.loop = bool(loop)
        if max_loops is not None:
            if isinstance(max_loops, bool) or not isinstance(max_loops, int) or max_loops < 1:
                raise PlaybackError(f"max_loops must be an integer >= 1 (or None), got {max_loops!r}")
        self.passes: int | None = max_loops if self.loop else 1
        info = bag_info(bag)
        self.info = info
        available = {t["name"]: t for t in info["topics"]}
        wanted = normalize_topics(topics)
        if wanted is not None:
            unknown = [t for t in wanted if t not in available]
            if unknown:
                have = ", ".join(sorted(available)) or "none"
                raise PlaybackError(f"{info['path']}: no topic {', '.join(unknown)} in this bag (its topics: {have})")
        self.selected = wanted
        names = wanted if wanted is not None else sorted(available)
        if info["start_ns"] is None or info["message_count"] == 0:
            extra = "; " + "; ".join(info["problems"]) if info.get("problems") else ""
            raise PlaybackError(f"{info['path']}: the bag holds no messages, nothing to play{extra}")
        qos = topic_qos(bag)
        self.topics: dict[str, TopicPlan] = {
            n: TopicPlan(n, available[n]["type"], int(available[n]["count"]), playback_qos(qos.get(n, [])))
            for n in names
        }
        if not any(p.count for p in self.topics.values()):
            raise PlaybackError(f"{info['path']}: no messages on {', '.join(names)}, nothing to play")
        self.start_ns = int(info["start_ns"])
        self.end_ns = int(info["end_ns"])
        #: Seconds from the start of a pass to the start of the next one.
        self.period_s = max((self.end_ns - self.start_ns) / 1e9 / self.rate, MIN_LOOP_PERIOD_S)

    @property
    def messages_per_pass(self) -> int:
        return sum(p.count for p in self.topics.values())

    @property
    def duration_s(self) -> float:
        """Seconds of one pass at this rate (last message's delay)."""
        return (self.end_ns - self.start_ns) / 1e9 / self.rate

    def __iter__(self) -> Iterator[Scheduled]:
        n = 0
        while self.passes is None or n < self.passes:
            offset = n * self.period_s
            for topic, msgtype, ts, raw in iter_raw_messages(self.bag, self.selected):
                yield Scheduled(offset + (ts - self.start_ns) / 1e9 / self.rate, topic, msgtype, raw)
            n += 1


def schedule(
    bag: str | os.PathLike[str],
    rate: float = 1.0,
    loop: bool = False,
    topics: Iterable[str] | str | None = None,
    *,
    max_loops: int | None = None,
) -> Iterator[Scheduled]:
    """The playback schedule of ``bag``: ``(delay_s, topic, msgtype, raw)`` in order.

    Validates at the call (see :class:`Playback`); with ``loop`` and no ``max_loops`` the
    iterator never ends."""
    return iter(Playback(bag, rate, loop, topics, max_loops=max_loops))


def execute_bag(bag: str | os.PathLike[str], actions_topic: str = TOPIC_ACTIONS) -> dict[str, Any]:
    """Replay the bag's action sequence in C MuJoCo here (no ROS): d and success.

    The last ActionSequence on ``actions_topic`` (default: the final actions of a result bag,
    the demonstration of a demo bag) runs at its own Δs from its recorded initial robot state.
    ``scene_matches`` is False when the task's scene file changed since the bag was written;
    ``recorded_distance`` is the result bag's summary d (None for a bag without one).
    """

    rec = read_actions(bag, actions_topic)
    rep = replay(get_task(rec.task), rec.actuator_targets, rec.delta, rec.initial_qpos, rec.initial_qvel)
    summary = read_summary(bag)
    return {
        **execute_report(bag, rec, float(rep.object_joint[-1]), "mujoco"),
        "recorded_distance": None if summary is None else float(summary.distance),
    }


def execute_report(bag: str | os.PathLike[str], rec: Any, q_final: float, engine: str) -> dict[str, Any]:
    """What every execute report holds: the bag and its action sequence `rec`, and d and
    success of the replay's final object joint `q_final` (d NaN when that is not finite)."""

    task = get_task(rec.task)
    finite = math.isfinite(q_final)
    return {
        "bag": str(bag),
        "mode": "execute",
        "engine": engine,
        "task": rec.task,
        "delta": [float(v) for v in rec.delta],
        "steps": rec.steps,
        "distance": float(task.distance(q_final)) if finite else math.nan,
        "distance_unit": task.unit,
        "success": bool(finite and task.succeeded(q_final)),
        "final_object_joint": q_final,
        "scene_matches": rec.scene_sha256 == scene_facts(task).sha256,
    }
