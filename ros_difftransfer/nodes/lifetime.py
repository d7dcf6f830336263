"""A node process's life: its DDS lease, dying with the process that started it, and a clean main loop."""

from __future__ import annotations

import ctypes
import faulthandler
import os
import signal
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from ros_difftransfer.nodes import entry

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
        "<discovery_config>\n"
        f"    <leaseDuration><sec>{int(LEASE_S)}</sec><nanosec>{int(LEASE_S * 1e9) % 1_000_000_000}</nanosec>"
        "</leaseDuration>\n"
        f"    <leaseAnnouncement><sec>{announce_ns // 1_000_000_000}</sec>"
        f"<nanosec>{announce_ns % 1_000_000_000}</nanosec></leaseAnnouncement>\n"
        "  </discovery_config></builtin></rtps></participant>\n"
        "</profiles></dds>\n"
    )
    path = Path(tempfile.gettempdir()) / f"ros_difftransfer_fastdds_{os.getuid()}.xml"
    try:
        if not path.is_file() or path.read_text() != text:
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(text)
            tmp.replace(path)
    except OSError:
        return  # no writable temp dir: the default lease, peers notice a death later
    os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(path)


def die_with_parent() -> bool:
    """For a node started by supervisor.start: get SIGTERM when that process dies (Linux prctl).

    Returns False when it has already died (the node should not start)."""
    parent = os.environ.get(PARENT_PID_ENV)
    if not parent:
        return True
    try:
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

    def serve(node: Any) -> None:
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

    try:
        return run_node(make_node, serve, args)
    finally:
        faulthandler.cancel_dump_traceback_later()


def run_node(
    make_node: Callable[[], Any], serve: Callable[[Any], None], args: list[str] | None, logger: str = "difftransfer"
) -> int:
    """``rclpy.init`` (no signal handlers: :mod:`.entry` catches the signals), build the node and
    ``serve`` it, then destroy it and shut the context down: every node process's frame.

    A context shut down from outside ends it as a signal does; any other exception becomes one
    fatal log line (the node's, or ``logger``'s when the node was not built) and exit code 1.
    Returns the process exit code."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = make_node()
        serve(node)
    except ExternalShutdownException:
        pass
    except Exception as exc:  # noqa: BLE001 - reported, then a non-zero exit
        (node.get_logger() if node is not None else rclpy.logging.get_logger(logger)).fatal(
            f"{type(exc).__name__}: {exc}"
        )
        return 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
