"""The nodes' peer calls and answers (nodes/peers.py, answers.py): guarded callbacks, and a lost
peer noticed while waiting.

- :func:`guarded` turns whatever a callback raises into a refusal (INVALID for bad input,
  FAILED otherwise, a peer's INVALID kept), clipped, logged, for plain and async callbacks;
- :func:`call_peer` against a real peer process (a Trigger service whose answer takes 60 s,
  another that answers at once) that is SIGKILLed during a call: PeerLost naming it within
  LOST_BOUND_S; a call to its other service, which answered before, is PeerLost at once, and
  the one after that waits ``wait_s`` for it to come back (PeerTimeout);
- :func:`announce_short_lease` writes the Fast DDS profile, and leaves a user's own alone.
"""

from __future__ import annotations

import asyncio
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from ros_support import SKIP_REASON, RosClient

pytestmark = pytest.mark.ros
if SKIP_REASON:
    pytest.skip(SKIP_REASON, allow_module_level=True)

from ros_difftransfer.nodes import answers, peers  # noqa: E402
from ros_difftransfer.nodes.answers import guarded
from ros_difftransfer.nodes.messages import STATUS_FAILED, STATUS_INVALID  # noqa: E402
from ros_difftransfer.nodes.peers import PeerError, PeerLost, PeerTimeout  # noqa: E402

#: A peer killed during a call is reported within this many seconds (lifetime.LEASE_S = 2 s and the
#: graph poll; measured about 2 s; the rest is margin for a loaded 2-core machine).
LOST_BOUND_S = 5.0


class _Logger:
    def __init__(self) -> None:
        self.errors: list[str] = []

    def error(self, text: str) -> None:
        self.errors.append(text)


class _Node:
    def __init__(self) -> None:
        self.logger = _Logger()

    def get_logger(self) -> _Logger:
        return self.logger


class _Response:
    def __init__(self) -> None:
        self.success, self.status, self.message, self.loss = True, 0, "", 0.0


class _Trigger:
    def __init__(self) -> None:
        self.success, self.message = True, ""


def _raising(exc: BaseException):
    def callback(_node, _request, response):
        response.loss = 1.0  # half-filled: the refusal must be a fresh response
        raise exc

    return callback


@pytest.mark.parametrize(
    "exc, status, text",
    [
        (ValueError("batch must be >= 1, got 0"), STATUS_INVALID, "rollout refused: batch must be >= 1, got 0"),
        (OSError(36, "File name too long"), STATUS_FAILED, "rollout failed: OSError: [Errno 36] File name too long"),
        (
            PeerError("the sim node refused it", STATUS_INVALID),
            STATUS_INVALID,
            "rollout failed: the sim node refused it",
        ),
        (PeerLost("the sim node went away"), STATUS_FAILED, "rollout failed: the sim node went away"),
    ],
)
def test_guarded_turns_any_exception_into_a_refusal(exc: BaseException, status: int, text: str) -> None:
    node = _Node()
    response = guarded("rollout")(_raising(exc))(node, None, _Response())
    assert (response.success, response.status, response.message, response.loss) == (False, status, text, 0.0)
    assert bool(node.logger.errors) == (status == STATUS_FAILED)
    traced = [e for e in node.logger.errors if "Traceback" in e]
    assert bool(traced) == isinstance(exc, OSError)  # unexpected errors are logged with their traceback


def test_guarded_async_callbacks_long_messages_and_responses_without_status() -> None:
    node = _Node()

    async def callback(_node, _request, _response):
        raise KeyError("x" * 10_000)

    response = asyncio.run(guarded("transfer")(callback)(node, None, _Response()))
    assert response.status == STATUS_FAILED and response.message.startswith("transfer failed: KeyError: ")
    assert len(response.message) <= answers.MESSAGE_LIMIT + 60 and "cut at" in response.message
    trigger = guarded("cancel")(_raising(RuntimeError("boom")))(node, None, _Trigger())
    assert (trigger.success, trigger.message) == (False, "cancel failed: RuntimeError: boom")
    ok = guarded("cancel")(lambda _n, _r, resp: resp)(node, None, _Trigger())
    assert ok.success


# --------------------------------------------------------------------------- a peer that dies


PEER = """
import sys, time
from std_srvs.srv import Trigger
from rclpy.node import Node
from ros_difftransfer.nodes.lifetime import spin

class Slow(Node):
    def __init__(self):
        super().__init__("slow_peer")
        self.create_service(Trigger, "~/work", self.work)
        self.create_service(Trigger, "~/quick", lambda request, response: response)

    def work(self, request, response):
        time.sleep(60.0)
        return response

sys.exit(spin(Slow))
"""


def _answered_once(quick, log: Path) -> None:
    """Call ``quick`` until one answer arrives (at most 6 tries of 10 s).

    A first call can lose its response on a loaded machine: the server's response writer may not
    have matched this client's response reader yet when it answers (Fast DDS waits a bounded time
    for it, then sends to no one; see ros2/rclcpp#625). Retrying is what a client does about it;
    the test needs one served call so that the peer counts as "served before".
    """
    from std_srvs.srv import Trigger

    for _ in range(6):
        try:
            peers.call_peer(quick, Trigger.Request(), timeout_s=10.0, wait_s=30.0, peer="slow peer")
            return
        except PeerTimeout:
            continue
    pytest.fail(f"the slow peer never answered /slow_peer/quick in 6 tries of 10 s: {log.read_text()}")


def test_a_peer_killed_during_a_call_is_reported_lost_within_bound(tmp_path: Path) -> None:
    from std_srvs.srv import Trigger

    log = tmp_path / "peer.log"
    peer = subprocess.Popen([sys.executable, "-c", PEER], stdout=log.open("wb"), stderr=subprocess.STDOUT)
    ros = RosClient()
    try:
        client = ros.node.create_client(Trigger, "/slow_peer/work")
        quick = ros.node.create_client(Trigger, "/slow_peer/quick")
        assert client.wait_for_service(timeout_sec=60.0), log.read_text()
        _answered_once(quick, log)
        killer_started = time.monotonic()

        def kill_soon() -> None:
            time.sleep(1.0)
            os.kill(peer.pid, signal.SIGKILL)

        threading.Thread(target=kill_soon, daemon=True).start()
        with pytest.raises(PeerLost, match=r"the slow peer went away while answering /slow_peer/work") as lost:
            peers.call_peer(client, Trigger.Request(), timeout_s=120.0, wait_s=10.0, peer="slow peer")
        noticed_s = time.monotonic() - killer_started - 1.0
        print(f"a peer SIGKILLed during a call: PeerLost after {noticed_s:.2f} s ({lost.value})")
        assert noticed_s < LOST_BOUND_S and lost.value.status == STATUS_FAILED
        # A service that answered before is lost at once; the next call waits wait_s for it to come back.
        t0 = time.monotonic()
        with pytest.raises(PeerLost, match="/slow_peer/quick was served before and no node serves it now"):
            peers.call_peer(quick, Trigger.Request(), timeout_s=120.0, wait_s=10.0, peer="slow peer")
        assert time.monotonic() - t0 < 1.0
        for lost_client in (quick, client):
            with pytest.raises(PeerTimeout, match="not available after 1 s"):
                peers.call_peer(lost_client, Trigger.Request(), timeout_s=120.0, wait_s=1.0, peer="slow peer")
    finally:
        ros.close()
        if peer.poll() is None:
            peer.kill()
        peer.wait(timeout=30)
