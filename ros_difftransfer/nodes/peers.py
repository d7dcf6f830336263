"""Calling a peer node from a worker thread, and handing a worker's result back to an async callback.

The rclpy habits that avoid deadlocks: no blocking ``Client.call()`` and no
``spin_until_future_complete`` inside a callback. Long work runs in a worker thread; the
callback is a coroutine that awaits :func:`run_in_thread`'s future, so the executor keeps
serving while it waits. Peer services are called *from the worker thread* with ``call_async``
and a ``threading.Event`` (:func:`call_peer`), bounded by a timeout, and the peer's service is
watched in the graph meanwhile, so that a peer that dies is noticed within seconds (the lease
of :mod:`.lifetime`), not at the timeout.
"""

from __future__ import annotations

import os
import threading
import time
import weakref
from collections.abc import Callable
from typing import Any, TypeVar

from rclpy.node import Node
from rclpy.task import Future

from ros_difftransfer.nodes.messages import STATUS_FAILED

T = TypeVar("T")

#: Period of the wake-up timer of nodes with async callbacks (see :func:`run_in_thread`).
HEARTBEAT_S = 0.25
#: How often :func:`call_peer` looks at the graph while it waits for an answer.
WATCH_S = 0.1


class PeerError(RuntimeError):
    """A peer node is missing, did not answer in time, or refused a request."""

    def __init__(self, message: str, status: int = STATUS_FAILED) -> None:
        super().__init__(message)
        self.status = status


class PeerTimeout(PeerError):
    """A peer's service did not appear or did not answer within the timeout."""


class PeerLost(PeerError):
    """A peer's service left the graph while a request to it was waiting for its answer."""


#: The clients whose service :func:`call_peer` has seen served (a later absence is a lost peer).
_served: weakref.WeakSet[Any] = weakref.WeakSet()


def ros_env_hint() -> str:
    """Where this process looks for peers, for error messages."""
    domain = os.environ.get("ROS_DOMAIN_ID", "0")
    scope = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
    return f"ROS_DOMAIN_ID={domain}, ROS_AUTOMATIC_DISCOVERY_RANGE={scope}"


def call_peer(
    client: Any,
    request: Any,
    *,
    timeout_s: float,
    wait_s: float,
    peer: str,
    should_stop: Callable[[], bool] | None = None,
    on_stop: Callable[[], None] | None = None,
) -> Any:
    """Call ``client``'s service from a worker thread and return the response.

    Never call this from an executor callback: it waits on a threading.Event that the
    executor (spinning in another thread) sets when the response arrives. Waits at most
    ``wait_s`` for the service to appear and ``timeout_s`` for the answer, then raises
    PeerTimeout naming the service and the node that should serve it. While waiting, the
    service is looked up in the graph every WATCH_S: once no node serves it (the peer died or
    was stopped; its DDS participant leaves the graph within LEASE_S) PeerLost is raised at
    once, naming it. A service that this client saw served before and is gone now is lost too
    (no ``wait_s``: the peer died between two calls). ``should_stop()`` is polled every 50 ms;
    once it is true ``on_stop()`` is called (to ask the peer to finish early; again every
    second, in case the first request overtook the call) and the wait goes on for the answer.
    """
    name = client.srv_name
    if not client.service_is_ready():
        if client in _served:
            _served.discard(client)
            raise PeerLost(
                f"the {peer} went away: {name} was served before and no node serves it now, so it "
                f"died or was stopped ({ros_env_hint()})"
            )
        deadline = time.monotonic() + wait_s
        while not client.service_is_ready():
            left = deadline - time.monotonic()
            if left <= 0:
                raise PeerTimeout(
                    f"service {name} is not available after {wait_s:g} s: is the {peer} running ({ros_env_hint()})?"
                )
            client.wait_for_service(timeout_sec=min(0.25, left))
    _served.add(client)
    done = threading.Event()
    future = client.call_async(request)
    future.add_done_callback(lambda _f: done.set())
    deadline = time.monotonic() + timeout_s
    next_stop = 0.0
    t0 = time.monotonic()
    poll = 0.05 if should_stop is not None else WATCH_S
    while not done.wait(max(0.0, min(poll, deadline - time.monotonic()))):
        if should_stop is not None and on_stop is not None and time.monotonic() >= next_stop and should_stop():
            next_stop = time.monotonic() + 1.0
            on_stop()
        if not client.service_is_ready() and not done.is_set():
            client.remove_pending_request(future)
            _served.discard(client)  # reported once: the next call waits wait_s for it to come back
            raise PeerLost(
                f"the {peer} went away while answering {name} ({time.monotonic() - t0:.1f} s into the "
                f"call): no node serves it any more, so it died or was stopped; the request is lost"
            )
        if time.monotonic() >= deadline:
            client.remove_pending_request(future)
            raise PeerTimeout(
                f"the {peer} did not answer {name} within {timeout_s:g} s "
                f"(raise the timeout parameter if it is busy compiling)"
            )
    if future.exception() is not None:
        raise PeerError(f"call to {name} failed: {future.exception()}")
    return future.result()


def run_in_thread(node: Node, fn: Callable[[], T], name: str) -> Future:
    """Run ``fn()`` in a new thread; an rclpy Future for its result that a coroutine can await.

    The thread wakes the executor after setting the result, so the awaiting callback resumes at
    once; the node's heartbeat timer (:func:`add_heartbeat`) covers the rare case where the wake
    lands while the coroutine is still being suspended.
    """
    future: Future = Future()

    def target() -> None:
        try:
            future.set_result(fn())
        except BaseException as exc:  # noqa: BLE001 - handed to the awaiting callback
            future.set_exception(exc)
        finally:
            executor = node.executor
            if executor is not None:
                executor.wake()

    threading.Thread(target=target, name=name, daemon=True).start()
    return future


def add_heartbeat(node: Node) -> None:
    """A do-nothing timer that makes the executor re-check suspended coroutines regularly."""
    node.create_timer(HEARTBEAT_S, lambda: None)
