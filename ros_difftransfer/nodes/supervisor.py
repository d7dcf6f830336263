"""The node processes: start them, wait until they answer, keep them running, stop them.

There is no ``launch`` / ``ros2`` CLI on PyPI, so this module stands in for them:

- :func:`up` (``difftransfer up``): starts the launched nodes of the node table
  (:mod:`.spec`) as subprocesses with the package's parameter file, waits until their services
  (and the planner's action) are ready, then keeps them running until Ctrl-C or SIGTERM, and
  stops them all (SIGINT, then SIGTERM, then SIGKILL after timeouts). A node that dies after
  that is started again (``ros2 launch``'s respawn, with a back-off: :class:`Respawn`) while
  the others keep running, and each step is logged. :func:`start` starts the nodes without
  blocking and without respawning (tests, benchmarks).
- :func:`run_node` (``difftransfer run NODE``): one node in this process.

Children inherit the environment: ``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE`` pick
the DDS domain and how far discovery reaches.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import yaml
from rclpy.action import ActionClient

from ros_difftransfer.nodes import entry
from ros_difftransfer.nodes.client import ros_node
from ros_difftransfer.nodes.lifetime import PARENT_PID_ENV
from ros_difftransfer.nodes.messages import interface_class
from ros_difftransfer.nodes.params import default_params_file, params_yaml
from ros_difftransfer.nodes.peers import PeerError, PeerTimeout, ros_env_hint
from ros_difftransfer.nodes.spec import SIM, TRANSFER, NodeSpec, launched, node_spec, sim_pool


@dataclass(frozen=True)
class Respawn:
    """When :func:`up` starts a dead node again: ``delay_s`` after its death, doubled for each
    death in a row that came less than ``stable_s`` after its start, at most ``max_delay_s``;
    never before its old endpoints left the graph (a peer waiting on the dead node must see it
    gone: :func:`.peers.call_peer`), unless that takes more than ``gone_wait_s``."""

    delay_s: float = 1.0
    max_delay_s: float = 30.0
    stable_s: float = 60.0
    gone_wait_s: float = 30.0

    def delay(self, quick_deaths: int) -> float:
        """Seconds before the next start after ``quick_deaths`` (>= 1) quick deaths in a row."""
        return min(self.max_delay_s, self.delay_s * 2.0 ** max(0, quick_deaths - 1))


class NodeProcesses:
    """Node processes started by :func:`start`; a context manager that stops them on exit."""

    def __init__(
        self,
        commands: dict[str, list[str]],
        logs: dict[str, Path | None],
        domain_id: int | None = None,
        env: dict[str, str] | None = None,
        specs: dict[str, NodeSpec] | None = None,
    ) -> None:
        self.commands = commands
        self.logs = logs
        self.specs = specs or {k: node_spec(k) for k in commands}
        self.domain_id = domain_id  # the nodes' DDS domain when it is not this process's
        self.env = dict(env or {})
        self.procs: dict[str, subprocess.Popen] = {}
        self.started: dict[str, float] = {}  # time.monotonic() of each node's last start
        self.restarts: dict[str, int] = {key: 0 for key in commands}
        self.ready_s: float | None = None

    def spawn(self, key: str) -> subprocess.Popen:
        """Start (or start again) node ``key``'s process; its output appends to its log."""
        out: IO[bytes] | None = None
        path = self.logs.get(key)
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            out = open(path, "ab")  # noqa: SIM115 - the child keeps it
        # Own session: a terminal's Ctrl-C reaches only this process, which stops the nodes in
        # order. PARENT_PID_ENV makes each node die with this process (lifetime.spin), with no
        # preexec_fn (unsafe after JAX or rclpy started threads).
        child_env = {**os.environ, **self.env, PARENT_PID_ENV: str(os.getpid())}
        try:
            proc = subprocess.Popen(
                self.commands[key],
                stdout=out,
                stderr=subprocess.STDOUT if out else None,
                env=child_env,
                start_new_session=True,
            )
        finally:
            if out is not None:
                out.close()
        if key in self.procs:
            self.restarts[key] += 1
        self.procs[key] = proc
        self.started[key] = time.monotonic()
        return proc

    def pids(self) -> str:
        """``name (pid N), ...`` of the running nodes, for the log."""
        return ", ".join(f"{self.specs[k].name} (pid {p.pid})" for k, p in self.procs.items())

    def __enter__(self) -> NodeProcesses:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def exited(self) -> dict[str, int]:
        """Nodes whose process has ended, with its exit code."""
        return {k: p.returncode for k, p in self.procs.items() if p.poll() is not None}

    def log_tail(self, key: str, lines: int = 30) -> str:
        path = self.logs.get(key)
        if path is None or not path.exists():
            return ""
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])

    def _died(self) -> None:
        dead = self.exited()
        if dead:
            key, code = next(iter(dead.items()))
            tail = self.log_tail(key)
            raise PeerError(
                f"node {self.specs[key].name} exited with code {code} before it was ready"
                + (f"; its log ends:\n{tail}" if tail else "")
            )

    def wait_ready(self, timeout: float = 600.0, should_stop: Callable[[], bool] | None = None) -> float:
        """Wait (wait_for_service / wait_for_server) until every node answers; returns the seconds taken.

        Raises PeerError when a node exits first, PeerTimeout when the timeout passes."""

        t0 = time.monotonic()
        deadline = t0 + timeout
        with ros_node("difftransfer_up", self.domain_id) as (node, _executor):
            for key in self.procs:
                for kind, name, type_name in self.specs[key].endpoints():
                    typ = interface_class(type_name)
                    client = ActionClient(node, typ, name) if kind == "action" else node.create_client(typ, name)
                    try:
                        while True:
                            self._died()
                            if should_stop is not None and should_stop():
                                raise KeyboardInterrupt
                            left = deadline - time.monotonic()
                            if left <= 0:
                                raise PeerTimeout(
                                    f"{self.specs[key].name}: {kind} {name} not ready after "
                                    f"{timeout:g} s ({ros_env_hint()})"
                                )
                            ok = (
                                client.wait_for_server(timeout_sec=min(1.0, left))
                                if kind == "action"
                                else client.wait_for_service(timeout_sec=min(1.0, left))
                            )
                            if ok:
                                break
                    finally:
                        client.destroy()
        self.ready_s = time.monotonic() - t0
        return self.ready_s

    def stop(self, timeout: float = 15.0) -> dict[str, int]:
        """Stop every node: SIGINT (rclpy shuts down cleanly), SIGTERM, then SIGKILL; exit codes."""
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            alive = [k for k in reversed(list(self.procs)) if self.procs[k].poll() is None]
            if not alive:
                break
            for k in alive:
                with contextlib.suppress(ProcessLookupError):
                    self.procs[k].send_signal(sig)
            deadline = time.monotonic() + wait
            for k in alive:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    self.procs[k].wait(timeout=max(0.0, deadline - time.monotonic()))
        return {k: p.returncode for k, p in self.procs.items()}


def pool_params(params: Path | None, sims: int, out: Path) -> Path:
    """A parameter file for a pool of `sims` sim nodes: `params` (None: the nodes' defaults) with the
    sim node's section copied to each of the pool's names, and the transfer node's ``sim_nodes``
    naming them all; written to `out`."""

    data = yaml.safe_load(params.read_text() if params is not None else params_yaml()) or {}
    pool = sim_pool(sims)
    sim_section = data.get(SIM.name, {"ros__parameters": {}})
    for spec in pool[1:]:
        data[spec.name] = yaml.safe_load(yaml.safe_dump(sim_section))
    transfer = data.setdefault(TRANSFER.name, {}).setdefault("ros__parameters", {})
    transfer["sim_nodes"] = ["/" + spec.name for spec in pool]
    out.write_text(yaml.safe_dump(data, sort_keys=False))
    return out


def start(
    nodes: Sequence[str] | None = None,
    params_file: str | Path | None = None,
    *,
    ros_args: Sequence[str] = (),
    env: dict[str, str] | None = None,
    log_dir: str | Path | None = None,
    ready_timeout: float | None = 600.0,
    sims: int = 1,
) -> NodeProcesses:
    """Start nodes (default: every launched node of the table) as subprocesses; wait until they are
    ready unless ``ready_timeout`` is None.

    ``params_file`` defaults to the package's config/params.yaml. With ``log_dir`` each node's
    output goes to ``<log_dir>/<node>.log``, else to this process's stdout/stderr. ``env`` adds
    to the children's environment; a ROS_DOMAIN_ID there is also where readiness is checked.
    ``sims`` > 1 starts a pool of sim nodes in the sim node's place (``difftransfer_sim``,
    ``difftransfer_sim_1``, ...; :func:`pool_params` gives them their parameters and the
    transfer node their names); ``nodes`` may name them (``sim_1``) one by one.
    """
    table = launched(sims)
    wanted = {node_spec(n).key for n in nodes} if nodes else {s.key for s in table}
    if SIM.key in wanted:
        wanted |= {s.key for s in sim_pool(sims)}
    specs: list[NodeSpec] = [s for s in table if s.key in wanted]
    params = Path(params_file) if params_file else default_params_file()
    if params is not None and not params.is_file():
        raise FileNotFoundError(f"parameter file {params} does not exist")
    if sims > 1:
        folder = Path(log_dir) if log_dir is not None else Path(tempfile.mkdtemp(prefix="difftransfer_up_"))
        folder.mkdir(parents=True, exist_ok=True)
        params = pool_params(params, sims, folder / f"params_{sims}_sims.yaml")
    commands: dict[str, list[str]] = {}
    logs: dict[str, Path | None] = {}
    for spec in specs:
        cmd = [sys.executable, "-m", "ros_difftransfer.nodes.entry", spec.executable, "--ros-args"]
        if spec is not SIM and spec.module == SIM.module:
            cmd += ["-r", f"__node:={spec.name}"]  # a pool's sim node: the same executable, its own name
        if params is not None:
            cmd += ["--params-file", str(params)]
        commands[spec.key] = cmd + list(ros_args)
        logs[spec.key] = Path(log_dir) / f"{spec.name}.log" if log_dir is not None else None
    domain = (env or {}).get("ROS_DOMAIN_ID")
    group = NodeProcesses(
        commands, logs, int(domain) if domain not in (None, "") else None, env, {spec.key: spec for spec in specs}
    )
    for key in commands:
        group.spawn(key)
    if ready_timeout is not None:
        try:
            group.wait_ready(ready_timeout)
        except BaseException:
            group.stop()
            raise
    return group


class _Endpoints:
    """Clients of every node's ready endpoints, to read from the graph whether a node serves."""

    def __init__(self, node: Any, specs: dict[str, NodeSpec]) -> None:

        self.clients: dict[str, list[Any]] = {}
        for key, spec in specs.items():
            for kind, name, type_name in spec.endpoints():
                typ = interface_class(type_name)
                client = ActionClient(node, typ, name) if kind == "action" else node.create_client(typ, name)
                self.clients.setdefault(key, []).append(client)

    @staticmethod
    def _ready(client: Any) -> bool:
        return bool(client.server_is_ready() if hasattr(client, "server_is_ready") else client.service_is_ready())

    def ready(self, key: str) -> bool:
        """Every endpoint of node ``key`` is served."""
        return all(self._ready(c) for c in self.clients.get(key, []))

    def gone(self, key: str) -> bool:
        """No endpoint of node ``key`` is served (a dead node's have left the graph)."""
        return not any(self._ready(c) for c in self.clients.get(key, []))


class _Supervision:
    """The respawn bookkeeping of :func:`up`: which node died, when it starts again, whether it serves."""

    def __init__(self, group: NodeProcesses, policy: Respawn, say: Callable[[str], None]) -> None:
        self.group, self.policy, self.say = group, policy, say
        self.quick_deaths: dict[str, int] = {key: 0 for key in group.procs}
        self.dead: dict[str, tuple[float, float]] = {}  # key: (time of death, earliest restart)
        self.waiting: dict[str, float] = {}  # restarted, not serving yet: key -> restart time

    def tick(self, endpoints: _Endpoints) -> None:
        now = time.monotonic()
        for key, code in self.group.exited().items():
            if key in self.dead:
                continue
            ran = now - self.group.started[key]
            self.quick_deaths[key] = self.quick_deaths[key] + 1 if ran < self.policy.stable_s else 1
            delay = self.policy.delay(self.quick_deaths[key])
            self.dead[key] = (now, now + delay)
            self.waiting.pop(key, None)
            tail = self.group.log_tail(key, 5)
            self.say(
                f"{self.group.specs[key].name} (pid {self.group.procs[key].pid}) exited with code {code} after "
                f"{ran:.1f} s; starting it again in {delay:g} s (restart {self.group.restarts[key] + 1}); "
                f"the other nodes keep running" + (f"; its log ends:\n{tail}" if tail else "")
            )
        for key, (died, due) in list(self.dead.items()):
            if now < due or not (endpoints.gone(key) or now - died > self.policy.gone_wait_s):
                continue
            del self.dead[key]
            proc = self.group.spawn(key)
            self.waiting[key] = now
            self.say(f"started {self.group.specs[key].name} again (pid {proc.pid}, restart {self.group.restarts[key]})")
        for key, since in list(self.waiting.items()):
            if endpoints.ready(key):
                del self.waiting[key]
                self.say(f"{self.group.specs[key].name} serves again, {now - since:.1f} s after its restart")


def up(
    nodes: Sequence[str] | None = None,
    params_file: str | Path | None = None,
    *,
    ros_args: Sequence[str] = (),
    ready_timeout: float = 600.0,
    out: IO[str] | None = None,
    respawn: Respawn | None = Respawn(),
    log_dir: str | Path | None = None,
    sims: int = 1,
) -> int:
    """``difftransfer up``: start the nodes, wait until ready, keep them running (a node that dies is
    started again as ``respawn`` says; None: stop them all instead) until Ctrl-C/SIGTERM, stop them all.
    The nodes' output goes to ``<log_dir>/<node>.log`` (None: to this process's), this
    function's own lines to ``out`` (default stderr).

    Returns the exit status: 0 after a signal, 1 when a node died before all were ready, was not
    ready in time, or died without ``respawn``."""
    out = out or sys.stderr

    def say(text: str) -> None:
        print(f"difftransfer up: {text}", file=out, flush=True)

    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    group = start(nodes, params_file, ros_args=ros_args, log_dir=log_dir, ready_timeout=None, sims=sims)
    code = 0
    try:
        try:
            seconds = group.wait_ready(ready_timeout, should_stop=stop.is_set)
        except KeyboardInterrupt:
            return 0
        except PeerError as exc:
            say(str(exc))
            code = 1
            return code
        say(f"{group.pids()} ready in {seconds:.1f} s ({ros_env_hint()}); Ctrl-C stops them")
        with ros_node("difftransfer_up", group.domain_id) as (node, _executor):
            endpoints = _Endpoints(node, group.specs)
            supervision = _Supervision(group, respawn, say) if respawn is not None else None
            while not stop.wait(0.25):
                if supervision is not None:
                    supervision.tick(endpoints)
                    continue
                dead = group.exited()
                if dead:
                    say(
                        f"{', '.join(f'{group.specs[k].name} exited with code {c}' for k, c in dead.items())};"
                        " stopping the others"
                    )
                    code = 1
                    break
        return code
    finally:
        codes = group.stop()
        say("stopped " + ", ".join(f"{group.specs[k].name} ({c})" for k, c in codes.items()))
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def run_node(name: str, args: Sequence[str] | None = None) -> int:
    """``difftransfer run NODE [--ros-args ...]``: one node in this process; its exit status."""
    spec = node_spec(name)
    return entry.launch(spec, [spec.console_script, *(args or [])])
