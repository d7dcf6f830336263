"""A node process stops on SIGINT or SIGTERM at any moment of its start (nodes/entry.py, common.spin).

- a signal while the node module imports (seconds of JAX and MuJoCo), while the node is being
  built, or just after it is ready: the process exits 0 within STOP_BOUND_S, with no traceback;
  before, a signal while importing came out as KeyboardInterrupt (or was swallowed by a gc
  callback, and the node served on, deaf to it), and rclpy's own handler, which shut the
  context down from its thread, raced the executor's first wait (lost signal, segfault);
- a signal while a callback runs: the node's ``close`` is called first (its work told to stop),
  then the callback is waited for; before, the executor waited for the callback to end on its
  own (a running transfer step: its whole budget) and only then called ``close``;
- a node process ends with :func:`entry.end_process` once its teardown is done, skipping the
  interpreter's finalization (JAX, torch, the garbage-collected remains of rclpy objects);
- the console scripts and ROS executables enter through nodes/entry.py;
- ``python -m ros_difftransfer.nodes.entry`` names the choices for an unknown node.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from ros_support import SKIP_REASON

from ros_difftransfer.nodes import entry
from ros_difftransfer.nodes.spec import NODES

#: A stopped node exits within this many seconds (measured: about 1 s; margin for a loaded machine).
STOP_BOUND_S = 30.0

INTERRUPTED_WHILE_BUILT = """
import os, signal, sys, time
from std_srvs.srv import Trigger
from rclpy.node import Node
from ros_difftransfer.nodes.lifetime import spin

class Interrupted(Node):
    def __init__(self):
        super().__init__("interrupted_peer")
        self.create_service(Trigger, "~/quick", lambda request, response: response)
        os.kill(os.getpid(), signal.{sig})  # the signal arrives while the node is being built
        time.sleep(0.5)
        print("built", flush=True)

    def close(self):
        print("closed", flush=True)

sys.exit(spin(Interrupted))
"""

WORKING = """
import sys, threading
from std_srvs.srv import Trigger
from rclpy.node import Node
from ros_difftransfer.nodes.lifetime import spin

class Working(Node):
    def __init__(self):
        super().__init__("working_peer_{pid}")
        self.stop = threading.Event()
        self.create_service(Trigger, "~/work", self.work)

    def work(self, request, response):
        print("working", flush=True)
        print("stopped" if self.stop.wait(600.0) else "ran out", flush=True)
        return response

    def close(self):
        print("closed", flush=True)
        self.stop.set()

sys.exit(spin(Working))
"""


def _started(cmd: list[str], marker: str) -> tuple[subprocess.Popen, list[str], threading.Event, threading.Thread]:
    """Start ``cmd`` (stderr into stdout); a thread collects its lines, setting the event at the
    first with ``marker``."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    seen = threading.Event()

    def read() -> None:
        for line in proc.stdout:
            lines.append(line)
            if marker in line:
                seen.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    return proc, lines, seen, reader


def _finish(proc: subprocess.Popen, timeout: float) -> tuple[int, str]:
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        pytest.fail(f"the node did not stop within {timeout} s of the signal:\n{out}")
    return proc.returncode, out


def test_every_console_script_enters_through_entry() -> None:
    for node in NODES:
        module, _, name = node.entry_point.partition(":")
        assert module == entry.__name__ and getattr(entry, name).__name__ == node.executable


def test_end_process_flushes_and_skips_the_interpreters_finalization() -> None:
    code = (
        "import atexit, logging, sys; from ros_difftransfer.nodes import entry\n"
        "atexit.register(lambda: print('finalized', flush=True))\n"
        "logging.basicConfig(stream=sys.stdout, format='%(message)s'); logging.warning('logged')\n"
        "sys.stdout.write('buffered'); sys.stderr.write('to stderr')\n"
        "entry.end_process(3)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert (done.returncode, done.stdout, done.stderr) == (3, "logged\nbuffered", "to stderr")


def test_an_unknown_executable_names_the_choices() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "ros_difftransfer.nodes.entry", "no_such_node"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 1 and "unknown node 'no_such_node': choose one of sim, transfer, planner" in done.stderr


@pytest.mark.ros
@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_a_signal_while_the_node_is_built_stops_it_cleanly(sig: str) -> None:
    if SKIP_REASON:
        pytest.skip(SKIP_REASON)
    proc = subprocess.Popen(
        [sys.executable, "-c", INTERRUPTED_WHILE_BUILT.format(sig=sig)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    code, out = _finish(proc, STOP_BOUND_S + 60.0)
    assert code == 0, out
    assert out.split() == ["built", "closed"], out  # built, not served, closed: no error on the way


@pytest.mark.ros
def test_a_signal_during_a_callback_tells_its_work_to_stop_before_waiting_for_it() -> None:
    if SKIP_REASON:
        pytest.skip(SKIP_REASON)
    from ros_support import RosClient
    from std_srvs.srv import Trigger

    # rclpy warns on stderr when the answer to the cancelled call finds no client: not the node's output.
    quiet = ["-W", "ignore::RuntimeWarning:rclpy.service"]
    proc, lines, working, reader = _started([sys.executable, *quiet, "-c", WORKING.format(pid=os.getpid())], "working")
    ros = RosClient()
    try:
        client = ros.node.create_client(Trigger, f"/working_peer_{os.getpid()}/work")
        assert client.wait_for_service(timeout_sec=120.0), "".join(lines)
        client.call_async(Trigger.Request())
        assert working.wait(120.0), "".join(lines)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        try:
            code = proc.wait(timeout=STOP_BOUND_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            pytest.fail(f"the node still waited for its callback {STOP_BOUND_S} s after SIGINT:\n{''.join(lines)}")
        reader.join(timeout=10.0)
        print(f"SIGINT during a callback: exit {code} after {time.monotonic() - t0:.1f} s")
    finally:
        ros.close()
        if proc.poll() is None:
            proc.kill()
    assert code == 0 and [line.strip() for line in lines] == ["working", "closed", "stopped"], "".join(lines)


@pytest.mark.ros
def test_sigint_at_any_moment_of_a_start_exits_0() -> None:
    """The transfer node as ``difftransfer up`` starts it, SIGINTed at four moments of its start."""
    if SKIP_REASON:
        pytest.skip(SKIP_REASON)
    cmd = [
        sys.executable,
        "-m",
        "ros_difftransfer.nodes.entry",
        "transfer_node",
        "--ros-args",
        "-r",
        f"__node:=entry_probe_{os.getpid()}",
    ]

    def stopped(proc: subprocess.Popen, lines: list[str], when: str) -> None:
        code = proc.wait(timeout=STOP_BOUND_S)
        out = "".join(lines)
        print(f"SIGINT {when}: exit {code}")
        assert code == 0 and "Traceback" not in out, f"SIGINT {when}: exit {code}\n{out}"

    t0 = time.monotonic()
    proc, lines, ready, _ = _started(cmd, "ready")
    assert ready.wait(300.0), "".join(lines)
    start_s = time.monotonic() - t0
    proc.send_signal(signal.SIGINT)
    stopped(proc, lines, "just after ready")
    for fraction in (0.3, 0.6, 0.9):  # while importing, importing, building the node (about)
        proc, lines, _, _ = _started(cmd, "ready")
        time.sleep(fraction * start_s)
        proc.send_signal(signal.SIGINT)
        stopped(proc, lines, f"{fraction * start_s:.1f} s into a {start_s:.1f} s start")
