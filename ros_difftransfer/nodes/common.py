"""What the nodes share: calling a peer from a worker thread, handing a worker's result back to
an async callback, parameters, a clean main loop; and, with their clients, the peer errors.

The rclpy habits that avoid deadlocks (../shared/notes/ros2-from-pypi.md): no blocking
``Client.call()`` and no ``spin_until_future_complete`` inside a callback. Long work runs in a
worker thread; the callback is a coroutine that awaits :func:`run_in_thread`'s future, so the
executor keeps serving while it waits. Peer services are called *from the worker thread* with
``call_async`` and a ``threading.Event`` (:func:`call_peer`), bounded by a timeout.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from typing import Any, TypeVar

import rclpy
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future

T = TypeVar("T")

#: Period of the wake-up timer of nodes with async callbacks (see :func:`run_in_thread`).
HEARTBEAT_S = 0.25
#: Set by supervisor.start for the nodes it starts: the pid whose death should stop the node.
PARENT_PID_ENV = "DIFFTRANSFER_PARENT_PID"


class PeerError(RuntimeError):
    """A peer node is missing, did not answer in time, or refused a request."""

    def __init__(self, message: str, status: int = 1) -> None:
        super().__init__(message)
        self.status = status


class PeerTimeout(PeerError):
    """A peer's service did not appear or did not answer within the timeout."""


def ros_env_hint() -> str:
    """Where this process looks for peers, for error messages."""
    domain = os.environ.get("ROS_DOMAIN_ID", "0")
    scope = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
    return f"ROS_DOMAIN_ID={domain}, ROS_AUTOMATIC_DISCOVERY_RANGE={scope}"


def call_peer(client: Any, request: Any, *, timeout_s: float, wait_s: float, peer: str,
              should_stop: Callable[[], bool] | None = None, on_stop: Callable[[], None] | None = None) -> Any:
    """Call ``client``'s service from a worker thread and return the response.

    Never call this from an executor callback: it waits on a threading.Event that the
    executor (spinning in another thread) sets when the response arrives. Waits at most
    ``wait_s`` for the service to appear and ``timeout_s`` for the answer, then raises
    PeerTimeout naming the service and the node that should serve it. While waiting,
    ``should_stop()`` is polled every 50 ms; once it is true ``on_stop()`` is called (to ask the
    peer to finish early; again every second, in case the first request overtook the call) and
    the wait goes on for the peer's answer.
    """
    name = client.srv_name
    if not client.service_is_ready():
        deadline = time.monotonic() + wait_s
        while not client.service_is_ready():
            left = deadline - time.monotonic()
            if left <= 0:
                raise PeerTimeout(
                    f"service {name} is not available after {wait_s:g} s: is the {peer} running "
                    f"({ros_env_hint()})?")
            client.wait_for_service(timeout_sec=min(0.25, left))
    done = threading.Event()
    future = client.call_async(request)
    future.add_done_callback(lambda _f: done.set())
    deadline = time.monotonic() + timeout_s
    next_stop = 0.0
    while not done.wait(0.05 if should_stop is not None else max(0.0, min(1.0, deadline - time.monotonic()))):
        if should_stop is not None and on_stop is not None and time.monotonic() >= next_stop and should_stop():
            next_stop = time.monotonic() + 1.0
            on_stop()
        if time.monotonic() >= deadline:
            client.remove_pending_request(future)
            raise PeerTimeout(f"the {peer} did not answer {name} within {timeout_s:g} s "
                              f"(raise the timeout parameter if it is busy compiling)")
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


def declare(node: Node, name: str, default: Any, description: str = "") -> Any:
    """Declare a parameter and return its value (a params-file value if given, else ``default``).

    An empty list in a YAML params file reaches rclpy as an uninitialised parameter; that, and
    an empty string array, give ``default``'s empty list.
    """
    from rcl_interfaces.msg import ParameterDescriptor

    descriptor = ParameterDescriptor(description=description)
    if isinstance(default, (list, tuple)) and not default:
        # rclpy would type an empty list as a byte array: declare a string array, set it if unset.
        node.declare_parameter(name, Parameter.Type.STRING_ARRAY, descriptor)
        try:
            node.get_parameter(name).value
        except ParameterUninitializedException:
            node.set_parameters([Parameter(name, Parameter.Type.STRING_ARRAY, [])])
    else:
        node.declare_parameter(name, list(default) if isinstance(default, tuple) else default, descriptor)
    return param(node, name, default)


#: The parameter of every node that serves tasks: a user's own task files, loaded at start.
TASK_FILES_PARAMETER = {
    "task_files": ([], "task YAML files to load at start, besides the built-in tasks (README: Your own task)"),
}


def load_task_files(node: Node) -> list[str]:
    """Register the tasks of the node's ``task_files`` parameter; their names. A bad file raises
    TaskFileError naming the file and the field, so the node does not start."""
    from ros_difftransfer.tasks import register_task_files

    return [task.name for task in register_task_files(p for p in param(node, "task_files", []) if p)]


def param(node: Node, name: str, default: Any = None) -> Any:
    """A parameter's current value; ``default`` when it is unset."""
    try:
        value = node.get_parameter(name).value
    except ParameterUninitializedException:
        return default
    if value is None:
        return default
    return list(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else value


def die_with_parent() -> bool:
    """For a node started by supervisor.start: get SIGTERM when that process dies (Linux prctl).

    Returns False when it has already died (the node should not start)."""
    parent = os.environ.get(PARENT_PID_ENV)
    if not parent:
        return True
    try:
        import ctypes
        import signal

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
    except Exception:  # noqa: BLE001 - not Linux: `up` still stops its nodes itself
        return True
    return os.getppid() == int(parent)


def spin(make_node: Callable[[], Any], args: list[str] | None = None, num_threads: int = 4) -> int:
    """``rclpy.init``, build the node, spin a MultiThreadedExecutor until Ctrl-C or SIGTERM, clean up.

    Returns the process exit code: 0 after a signal, 1 when the node could not start.
    """
    if not die_with_parent():
        return 1
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = make_node()
        executor = MultiThreadedExecutor(num_threads=num_threads)
        executor.add_node(node)
        try:
            executor.spin()
        finally:
            executor.shutdown(timeout_sec=1.0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - reported, then a non-zero exit
        if rclpy.ok():
            (node.get_logger() if node is not None else rclpy.logging.get_logger("difftransfer")).fatal(
                f"{type(exc).__name__}: {exc}")
            code = 1
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
