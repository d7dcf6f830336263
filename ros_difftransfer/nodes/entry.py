"""Where a node process starts: SIGINT and SIGTERM become a flag before the heavy imports.

A node module imports JAX, MuJoCo and rclpy at its top, which takes seconds. A Ctrl-C in that
time raises KeyboardInterrupt at whatever line runs, and where that line is a gc callback (JAX
registers one) or a library's ``except BaseException``, the interrupt is swallowed or turned
into another error: the node then started and served on, deaf to the signal it was sent. So
every console script and ROS executable enters here (standard library only): :func:`catch`
runs first, the node module is imported after, and its loop (``lifetime.spin``) stops when it
finds :data:`STOP` set, before it builds the node or between two waits.

``python -m ros_difftransfer.nodes.entry NODE [args...]`` does the same for one launched node,
named as :func:`.spec.node_spec` takes it (``transfer_node``, ``transfer``, ...);
``difftransfer up`` starts its nodes that way.

A node process ends with :func:`end_process` once its own teardown is done: the node destroyed,
the context shut down, a bag closed. What the interpreter's finalization would still do is tear
down JAX's XLA runtime and torch and collect what is left of rclpy's and Fast DDS's objects in
no set order: about 1 s of a node's 1.0-1.2 s exit after SIGINT, and the only part of it without
a bound (one CI run's planner outlived SIGINT and SIGTERM until its SIGKILL).
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import os
import signal
import sys
import threading
from collections.abc import Callable
from typing import NoReturn

from ros_difftransfer.nodes.spec import LAUNCHED, PLANNER, PLAYER, RECORDER, SIM, TRANSFER, NodeSpec, node_spec

#: Set by SIGINT or SIGTERM once :func:`catch` has run in this process's main thread.
STOP = threading.Event()


def _request_stop(_signum: int, _frame: object) -> None:
    STOP.set()


def catch() -> threading.Event:
    """From now on SIGINT and SIGTERM only set :data:`STOP` (returned); a no-op off the main thread.

    For a process that ends when the flag is seen; rclpy's own handlers must stay off
    (``rclpy.init(signal_handler_options=SignalHandlerOptions.NO)``): they shut the context down
    from their own thread, racing the main thread (a signal between a node's start and its first
    wait was lost, crashed the process or made its own shutdown raise)."""
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, _request_stop)
    return STOP


def launch(spec: NodeSpec, args: list[str] | None = None) -> int:
    """Run ``spec``'s node module's ``main(args)`` in this process; its exit status.

    The player plays a bag to its end and stops on KeyboardInterrupt, so its signals are left
    as Python has them; every other node catches them first (:func:`catch`)."""
    if spec is not PLAYER:
        catch()
        if STOP.is_set():
            return 0
    module = importlib.import_module(spec.module)
    return int(module.main(args))


def end_process(code: int) -> NoReturn:
    """Flush stdout, stderr and logging, then exit with ``code`` at once (``os._exit``).

    Only for a process whose main work returned with its teardown done (see the module
    docstring); an exception or SystemExit on the way (argparse's usage error) exits as usual."""
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


def _entry(spec: NodeSpec) -> Callable[[], NoReturn]:
    def main() -> NoReturn:
        end_process(launch(spec))

    main.__name__ = main.__qualname__ = spec.executable
    main.__doc__ = f"Console script ``{spec.console_script}`` and ROS executable ``{spec.executable}``."
    return main


sim_node = _entry(SIM)
transfer_node = _entry(TRANSFER)
planner_node = _entry(PLANNER)
recorder_node = _entry(RECORDER)
player_node = _entry(PLAYER)


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(
            f"usage: python -m {__spec__.name} NODE [args...] (one of {', '.join(n.executable for n in LAUNCHED)})"
        )
    from ros_difftransfer.nodes import entry  # the imported module, whose STOP lifetime.spin reads

    entry.end_process(entry.launch(node_spec(sys.argv.pop(1))))
