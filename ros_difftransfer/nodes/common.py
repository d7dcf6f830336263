"""What the nodes share: calling a peer from a worker thread, handing a worker's result back to
an async callback, guarded callbacks, parameters, a clean main loop; and, with their clients,
the peer errors.

The rclpy habits that avoid deadlocks (../shared/notes/ros2-from-pypi.md): no blocking
``Client.call()`` and no ``spin_until_future_complete`` inside a callback. Long work runs in a
worker thread; the callback is a coroutine that awaits :func:`run_in_thread`'s future, so the
executor keeps serving while it waits. Peer services are called *from the worker thread* with
``call_async`` and a ``threading.Event`` (:func:`call_peer`), bounded by a timeout, and the
peer's service is watched in the graph meanwhile, so that a peer that dies is noticed within
seconds (:data:`LEASE_S`), not at the timeout.

Every service callback is wrapped by :func:`guarded`: whatever it raises becomes a refusal
(STATUS_INVALID for bad input, STATUS_FAILED otherwise) with a message, and the node keeps
serving.
"""

from __future__ import annotations

import faulthandler
import functools
import inspect
import os
import tempfile
import threading
import time
import traceback
import weakref
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import rclpy
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from ros_difftransfer.nodes import entry
from ros_difftransfer.nodes.convert import STATUS_FAILED, STATUS_INVALID

T = TypeVar("T")

#: Period of the wake-up timer of nodes with async callbacks (see :func:`run_in_thread`).
HEARTBEAT_S = 0.25
#: How often the main loop of :func:`spin` looks whether a signal asked it to stop.
SIGNAL_POLL_S = 0.1

#: Seconds a node's teardown (close, executor shutdown, callbacks joined, node destroyed) may take
#: before it dumps its threads' stacks and exits 1: measured 7 ms; below the supervisor's 15 s
#: SIGINT grace, so a hang is located in the node's log rather than ended by SIGKILL.
TEARDOWN_LIMIT_S = 10.0
#: Set by supervisor.start for the nodes it starts: the pid whose death should stop the node.
PARENT_PID_ENV = "DIFFTRANSFER_PARENT_PID"
#: The liveliness lease the nodes announce (Fast DDS; its default is 20 s): a node that dies
#: leaves its peers' graph this long after its last announcement (every LEASE_S / 4).
LEASE_S = 2.0
#: How often :func:`call_peer` looks at the graph while it waits for an answer.
WATCH_S = 0.1
#: Longest ``message`` a guarded callback answers with (echoed values are cut shorter: convert.short).
MESSAGE_LIMIT = 2000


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


def call_peer(client: Any, request: Any, *, timeout_s: float, wait_s: float, peer: str,
              should_stop: Callable[[], bool] | None = None, on_stop: Callable[[], None] | None = None) -> Any:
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
            raise PeerLost(f"the {peer} went away: {name} was served before and no node serves it now, so it "
                           f"died or was stopped ({ros_env_hint()})")
        deadline = time.monotonic() + wait_s
        while not client.service_is_ready():
            left = deadline - time.monotonic()
            if left <= 0:
                raise PeerTimeout(
                    f"service {name} is not available after {wait_s:g} s: is the {peer} running "
                    f"({ros_env_hint()})?")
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
            raise PeerLost(f"the {peer} went away while answering {name} ({time.monotonic() - t0:.1f} s into the "
                           f"call): no node serves it any more, so it died or was stopped; the request is lost")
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


def clip(text: str, limit: int = MESSAGE_LIMIT) -> str:
    """``text`` cut to ``limit`` characters (saying so): a response's message stays readable."""
    return text if len(text) <= limit else f"{text[:limit]}... (cut at {limit} of {len(text)} characters)"


def failure(exc: BaseException, what: str) -> tuple[int, str]:
    """The status and message of a request that ``exc`` ended: bad input (ValueError) is INVALID,
    a peer's refusal keeps the peer's INVALID, anything else is FAILED."""
    if isinstance(exc, PeerError):
        return (STATUS_INVALID if exc.status == STATUS_INVALID else STATUS_FAILED), f"{what} failed: {exc}"
    if isinstance(exc, ValueError):
        return STATUS_INVALID, f"{what} refused: {exc}"
    return STATUS_FAILED, f"{what} failed: {type(exc).__name__}: {exc}"


def refuse(response: Any, status: int, message: str) -> Any:
    """``response`` (a service response or an action result) with success false, ``status`` and
    ``message`` (clipped); a response without a status field (std_srvs/Trigger) gets the rest."""
    response.success = False
    if hasattr(response, "status"):
        response.status = int(status)
    response.message = clip(message)
    return response


def guarded(what: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Decorator of a node's service callback ``(self, request, response)``, plain or async: any
    exception it raises becomes a fresh response refused as :func:`failure` says, logged (with
    the traceback when it is not a ValueError or PeerError), so the node keeps serving."""

    def wrap(fn: Callable[..., Any]) -> Callable[..., Any]:
        def answer(node: Node, response: Any, exc: Exception) -> Any:
            status, message = failure(exc, what)
            if status != STATUS_INVALID:
                detail = "" if isinstance(exc, (ValueError, PeerError)) else "\n" + traceback.format_exc()
                node.get_logger().error(clip(message) + detail)
            return refuse(type(response)(), status, message)

        if inspect.iscoroutinefunction(fn):
            @functools.wraps(fn)
            async def run_async(node: Node, request: Any, response: Any) -> Any:
                try:
                    return await fn(node, request, response)
                except Exception as exc:  # noqa: BLE001 - every failure is an answer
                    return answer(node, response, exc)

            return run_async

        @functools.wraps(fn)
        def run(node: Node, request: Any, response: Any) -> Any:
            try:
                return fn(node, request, response)
            except Exception as exc:  # noqa: BLE001 - every failure is an answer
                return answer(node, response, exc)

        return run

    return wrap


def announce_short_lease() -> None:
    """Make this process's DDS participant announce a LEASE_S liveliness lease (Fast DDS).

    With Fast DDS's default lease (20 s) a peer waiting on a node that was killed would see it in
    the graph for 20 s more; with LEASE_S it notices within about that. Done through a default
    participant profile (FASTRTPS_DEFAULT_PROFILES_FILE) written once per user, before rclpy.init;
    a profile file of the user's own is left alone (set the lease there)."""
    if os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE") or os.environ.get("FASTDDS_DEFAULT_PROFILES_FILE"):
        return
    announce_ns = int(LEASE_S * 1e9 / 4)
    text = (
        '<?xml version="1.0" encoding="UTF-8" ?>\n'
        '<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"><profiles>\n'
        '  <participant profile_name="ros_difftransfer_node" is_default_profile="true"><rtps><builtin>'
        '<discovery_config>\n'
        f'    <leaseDuration><sec>{int(LEASE_S)}</sec><nanosec>{int(LEASE_S * 1e9) % 1_000_000_000}</nanosec>'
        '</leaseDuration>\n'
        f'    <leaseAnnouncement><sec>{announce_ns // 1_000_000_000}</sec>'
        f'<nanosec>{announce_ns % 1_000_000_000}</nanosec></leaseAnnouncement>\n'
        '  </discovery_config></builtin></rtps></participant>\n'
        '</profiles></dds>\n')
    path = Path(tempfile.gettempdir()) / f"ros_difftransfer_fastdds_{os.getuid()}.xml"
    try:
        if not path.is_file() or path.read_text() != text:
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(text)
            tmp.replace(path)
    except OSError:
        return  # no writable temp dir: the default lease, peers notice a death later
    os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(path)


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


def join_callbacks(executor: Any) -> None:
    """Wait for the callbacks still running in a MultiThreadedExecutor's threads.

    Its shutdown() does not wait for them (rclpy 7.1: the wait is skipped once the flag is
    set), and a node destroyed under a running callback can take the process down with it."""
    pool = getattr(executor, "_executor", None)
    if pool is not None:
        pool.shutdown(wait=True, cancel_futures=True)


def spin(make_node: Callable[[], Any], args: list[str] | None = None, num_threads: int = 4) -> int:
    """``rclpy.init``, build the node, spin a MultiThreadedExecutor until Ctrl-C or SIGTERM, clean up.

    SIGINT and SIGTERM set a flag (:func:`entry.catch`, from the process's first line when it
    started through :mod:`.entry`) that the loop looks at every :data:`SIGNAL_POLL_S`; then the
    node's ``close`` is called (its running work told to stop), the executor shut down and its
    running callbacks joined, the node destroyed and the context shut down, in that order, from
    this thread. A teardown still running after :data:`TEARDOWN_LIMIT_S` writes every thread's
    stack to stderr and exits 1 (faulthandler), so a hang says where it is rather than waiting
    for a supervisor's SIGKILL. Returns the process exit code: 0 after a signal, 1 when the node
    could not start.
    """
    if not die_with_parent():
        return 1
    faulthandler.enable()  # a crash inside a native library leaves every thread's Python stack in the log
    announce_short_lease()
    stop = entry.catch()
    if stop.is_set():
        return 0
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        node = make_node()
        executor = MultiThreadedExecutor(num_threads=num_threads)
        executor.add_node(node)
        try:
            while not stop.is_set() and executor.context.ok():
                executor.spin_once(timeout_sec=SIGNAL_POLL_S)
        finally:
            faulthandler.dump_traceback_later(TEARDOWN_LIMIT_S, exit=True)
            close = getattr(node, "close", None)
            if close is not None:
                close()
            executor.shutdown(timeout_sec=1.0)
            join_callbacks(executor)
    except ExternalShutdownException:
        pass
    except Exception as exc:  # noqa: BLE001 - reported, then a non-zero exit
        (node.get_logger() if node is not None else rclpy.logging.get_logger("difftransfer")).fatal(
            f"{type(exc).__name__}: {exc}")
        code = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        faulthandler.cancel_dump_traceback_later()
    return code
