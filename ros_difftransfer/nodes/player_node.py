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
import json
import os
import signal
import sys
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from rclpy.utilities import remove_ros_args

from ros_difftransfer.bags import TOPIC_ACTIONS, BagError
from ros_difftransfer.nodes.peers import PeerError
from ros_difftransfer.nodes.player_execute import DEFAULT_SIM, PlayerRos, SimPeer, execute_via_ros
from ros_difftransfer.nodes.player_playback import Pacing, parse_remaps, republish
from ros_difftransfer.views.playback import Playback, PlaybackError

__all__ = ["execute_via_ros", "main", "play"]


# --------------------------------------------------------------------------- playback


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
    ros = PlayerRos(ros_args, domain_id)
    if execute:
        if loop or topics is not None or float(rate) != 1.0 or list(remap):
            raise PlaybackError(
                "--execute sends the bag's action sequence to the sim node; "
                "--rate, --loop, --topics and --remap apply to playback only"
            )
        return execute_via_ros(bag, actions_topic, SimPeer(sim, peer_wait, timeout), ros)
    pacing = Pacing(
        float(timeout), int(wait_for_subscribers), float(start_delay_s), parse_remaps(remap), should_stop, on_message
    )
    pb = Playback(bag, rate, loop, topics, max_loops=max_loops)
    return republish(pb, pacing, ros, explicit=topics is not None)


def build_parser() -> argparse.ArgumentParser:
    """The console script's options, named as :func:`play`'s keywords; one left out is absent from
    the parsed namespace (``argparse.SUPPRESS``), so :func:`play`'s own default holds."""
    p = argparse.ArgumentParser(
        prog="difftransfer-player", description=__doc__.splitlines()[0], argument_default=argparse.SUPPRESS
    )
    p.add_argument("bag", help="a rosbag2 bag directory (or its .mcap file)")
    p.add_argument("--rate", type=float, help="playback speed factor (2: twice as fast)")
    p.add_argument("--loop", action="store_true", help="repeat the bag until interrupted")
    p.add_argument("--max-loops", type=int, help="with --loop: stop after this many passes")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="play only these topics")
    p.add_argument(
        "--remap",
        nargs="+",
        metavar="FROM:=TO",
        help="publish bag topic FROM as TO (e.g. /difftransfer/joint_trajectory:=/arm_controller/joint_trajectory)",
    )
    p.add_argument(
        "--execute", action="store_true", help="send the bag's action sequence to the sim node and report d and success"
    )
    p.add_argument(
        "--timeout", type=float, help="seconds to wait for the sim node's answer (--execute) or for subscribers"
    )
    p.add_argument("--peer-wait", type=float, help="seconds for the sim node to appear (--execute)")
    p.add_argument("--sim", help="the sim node's name (--execute)")
    p.add_argument(
        "--wait-subscribers",
        type=int,
        metavar="N",
        dest="wait_for_subscribers",
        help="wait until every played topic has N subscribers before starting",
    )
    p.add_argument("--start-delay", type=float, dest="start_delay_s", help="seconds to wait before the first message")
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
    options = vars(build_parser().parse_args(remove_ros_args(argv)[1:]))
    as_json = options.pop("json", False)
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        out = play(**options, ros_args=ros_args or None)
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
    print(json.dumps(out) if as_json else format_result(out), flush=True)
    if out["mode"] == "execute":
        return 0 if out["success"] else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
