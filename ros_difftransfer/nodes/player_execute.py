"""The player's execute mode: a bag's actions sent to the sim node's ``~/rollout``, its C-engine replay
watched on ``joint_states`` and reported as ``difftransfer verify`` would."""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from difftransfer_interfaces.srv import Rollout
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from ros_difftransfer.bags import read_actions
from ros_difftransfer.nodes.client import ros_node, spin_until
from ros_difftransfer.nodes.messages import STATUS_NAMES, record_to_msg
from ros_difftransfer.nodes.peers import PeerError, PeerTimeout, ros_env_hint
from ros_difftransfer.nodes.spec import PLAYER, SIM
from ros_difftransfer.tasks import get_task
from ros_difftransfer.views.playback import execute_report

DEFAULT_SIM = "/" + SIM.name
#: Seconds to wait for the sim node's JointState replay after its rollout answered.
JOINT_STATES_WAIT_S = 10.0


@dataclass(frozen=True)
class PlayerRos:
    """Where the player's node lives, in either mode: its ROS arguments and its domain (None: the
    environment's)."""

    ros_args: Sequence[str] | None = None
    domain_id: int | None = None

    def node(self) -> contextlib.AbstractContextManager:
        """The player's node in a private context (no signal handlers) and its executor."""
        return ros_node(PLAYER.name, self.domain_id, ros_args=self.ros_args, unique=False)


@dataclass(frozen=True)
class SimPeer:
    """The sim node that the execute mode sends a bag's actions to: its name, how long its service
    may take to appear (``peer_wait``, s) and to answer (``timeout``, s)."""

    sim: str
    peer_wait: float
    timeout: float


def _sim_topic(sim: str, relative: str) -> str:
    ns = sim.rstrip("/").rpartition("/")[0]
    return f"{ns}/{relative}" if ns else f"/{relative}"


def execute_via_ros(bag: str | os.PathLike[str], actions_topic: str, peer: SimPeer, ros: PlayerRos) -> dict[str, Any]:
    """Send the bag's action sequence (on ``actions_topic``) to the sim node's ``~/rollout``
    (publish_joint_states) and report the replay's d and success; see the module docstring.

    The first request of a task compiles its rollout: ``peer.timeout`` allows for that. Raises
    PeerTimeout when the sim node is missing or does not answer, PeerError when it refuses the
    sequence or its JointState replay does not arrive, BagError when the bag holds no action
    sequence.
    """
    sim, peer_wait, timeout = peer.sim, peer.peer_wait, peer.timeout
    rec = read_actions(bag, actions_topic)
    task = get_task(rec.task)
    names = [*task.joint_names, task.object_joint]
    request = Rollout.Request(actions=record_to_msg(rec), publish_joint_states=True)
    service = f"{sim.rstrip('/')}/rollout"
    topic = _sim_topic(sim, "joint_states")
    t_start = time.monotonic()
    with ros.node() as (node, executor):
        frames: list[tuple[list[str], np.ndarray]] = []
        listening = [False]

        def on_state(msg: Any) -> None:
            try:
                if listening[0] and list(msg.name) == names:
                    frames.append((list(msg.name), np.array(msg.position, dtype=float)))
            except Exception as exc:  # noqa: BLE001 - a bad message is skipped, the count then tells
                node.get_logger().warning(f"skipped a JointState on {topic}: {type(exc).__name__}: {exc}")

        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=max(1000, 2 * rec.steps),
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
        )
        sub = node.create_subscription(JointState, topic, on_state, qos)
        client = node.create_client(Rollout, service)

        deadline = time.monotonic() + peer_wait
        if not spin_until(executor, client.service_is_ready, deadline):
            raise PeerTimeout(
                f"service {service} is not available after {peer_wait:g} s: is the sim node running "
                f"({ros_env_hint()})? Start it with `difftransfer up` or `difftransfer run sim`"
            )
        if not spin_until(executor, lambda: sub.get_publisher_count() > 0, deadline + 5.0):
            raise PeerTimeout(
                f"the sim node's {topic} publisher did not appear within {peer_wait + 5.0:g} s ({ros_env_hint()})"
            )
        response = None
        for attempt in (1, 2):  # a second try if the replay was lost to a discovery race
            frames.clear()
            listening[0] = True
            future = client.call_async(request)
            if not spin_until(executor, future.done, time.monotonic() + timeout):
                client.remove_pending_request(future)
                raise PeerTimeout(
                    f"the sim node did not answer {service} within {timeout:g} s (raise the "
                    "timeout if it is compiling the task on a busy machine)"
                )
            if future.exception() is not None:
                raise PeerError(f"call to {service} failed: {future.exception()}")
            response = future.result()
            if not response.success:
                raise PeerError(
                    f"the sim node refused the bag's actions "
                    f"({STATUS_NAMES.get(response.status, response.status)}): {response.message}",
                    int(response.status),
                )
            if spin_until(executor, lambda: len(frames) >= rec.steps, time.monotonic() + JOINT_STATES_WAIT_S):
                break
            if attempt == 2:
                raise PeerError(
                    f"the sim node answered, but only {len(frames)} of its {rec.steps} JointState "
                    f"messages arrived on {topic} within {JOINT_STATES_WAIT_S:g} s"
                )
        listening[0] = False
    assert response is not None
    q_final = float(frames[rec.steps - 1][1][-1])
    return {
        **execute_report(bag, rec, q_final, "mujoco (sim node replay)"),
        "distance_mjx": float(response.distance),
        "success_mjx": bool(response.task_success),
        "loss": float(response.loss),
        "joint_states": rec.steps,
        "message": response.message,
        "wall_s": round(time.monotonic() - t_start, 3),
    }
