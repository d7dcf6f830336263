"""Start the nodes as processes, list the ROS graph, run one node, send a transfer via ROS.

There is no ``launch`` / ``ros2`` CLI on PyPI, so this module stands in for them:

- :func:`up` (``difftransfer up``): starts the three nodes as subprocesses with the package's
  parameter file, waits until their services (and the planner's action) are ready, then
  keeps them running until Ctrl-C or SIGTERM, and stops them all (SIGINT, then SIGTERM, then
  SIGKILL after timeouts). :func:`start` does the same without blocking (tests, benchmarks).
- :func:`graph` (``difftransfer graph``): nodes, topics, services and actions from rclpy's
  graph API.
- :func:`run_node` (``difftransfer run NODE``): one node in this process.
- :func:`transfer_via_ros` (``difftransfer transfer ... --via-ros``): asks a running planner
  and returns the same JSON object as ``RunResult.to_json()``.

Children inherit the environment: ``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE`` pick
the DDS domain and how far discovery reaches.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from ros_difftransfer.nodes import NODE_NAMES, PLANNER_NODE, SIM_NODE, TRANSFER_NODE
from ros_difftransfer.nodes.common import PARENT_PID_ENV

MODULES = {
    "sim": "ros_difftransfer.nodes.sim_node",
    "transfer": "ros_difftransfer.nodes.transfer_node",
    "planner": "ros_difftransfer.nodes.planner_node",
}
#: Start order; stop in reverse.
ORDER = ("sim", "transfer", "planner")
PACKAGE = "ros_difftransfer"


class RosTransferError(RuntimeError):
    """The nodes could not be reached, refused the request or did not answer in time."""

    def __init__(self, message: str, status: int | None = None) -> None:
        super().__init__(message)
        self.status = status


# --------------------------------------------------------------------------- helpers


def node_key(name: str) -> str:
    """``sim`` / ``sim_node`` / ``difftransfer_sim`` / ``difftransfer-sim-node`` -> ``sim``."""
    key = name.strip().strip("/").replace("-", "_")
    key = key.removeprefix("difftransfer_").removesuffix("_node")
    if key not in NODE_NAMES:
        raise ValueError(f"unknown node {name!r}: choose one of {', '.join(NODE_NAMES)}")
    return key


def default_params_file() -> Path | None:
    """The package's config/params.yaml: installed (ament share) or next to the sources."""
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        path = Path(prefix) / "share" / PACKAGE / "config" / "params.yaml"
        if path.is_file():
            return path
    path = Path(__file__).resolve().parents[2] / "config" / "params.yaml"
    return path if path.is_file() else None


_counter = itertools.count()


@contextlib.contextmanager
def ros_node(name: str, domain_id: int | None = None, *, ros_args: Sequence[str] | None = None,
             unique: bool = True) -> Iterator[tuple[Any, Any]]:
    """A short-lived node in a private context (no signal handlers), with its executor.

    ``domain_id`` None: ROS_DOMAIN_ID of this process. ``ros_args``: ``--ros-args ...`` for the
    context. ``unique``: suffix the name with the pid and a counter (a helper node), else use
    ``name`` as it is (a node that others look up by name)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    context = Context()
    args = None if ros_args is None else [name, *ros_args]
    rclpy.init(args=args, context=context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    node = executor = None
    try:
        node = rclpy.create_node(f"{name}_{os.getpid()}_{next(_counter)}" if unique else name, context=context,
                                 start_parameter_services=False, enable_rosout=False)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        yield node, executor
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=0)
        if node is not None:
            node.destroy_node()
        context.try_shutdown()


def _env_hint() -> str:
    return (f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}, "
            f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET')}")


def ready_endpoints(key: str) -> list[tuple[str, str, Any]]:
    """What must answer before a node counts as ready: (kind, name, type)."""
    from difftransfer_interfaces.action import Transfer
    from difftransfer_interfaces.srv import Rollout, RolloutGrad, TransferStep, TransferToDelta

    return {
        "sim": [("service", f"/{SIM_NODE}/rollout", Rollout), ("service", f"/{SIM_NODE}/rollout_grad", RolloutGrad)],
        "transfer": [("service", f"/{TRANSFER_NODE}/transfer_step", TransferStep)],
        "planner": [("service", f"/{PLANNER_NODE}/transfer_to_delta", TransferToDelta),
                    ("action", f"/{PLANNER_NODE}/transfer", Transfer)],
    }[key]


# --------------------------------------------------------------------------- processes


class NodeProcesses:
    """Node processes started by :func:`start`; a context manager that stops them on exit."""

    def __init__(self, procs: dict[str, subprocess.Popen], logs: dict[str, Path | None],
                 domain_id: int | None = None) -> None:
        self.procs = procs
        self.logs = logs
        self.domain_id = domain_id  # the nodes' DDS domain when it is not this process's
        self.ready_s: float | None = None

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
            raise RosTransferError(f"node {NODE_NAMES[key]} exited with code {code} before it was ready"
                                   + (f"; its log ends:\n{tail}" if tail else ""))

    def wait_ready(self, timeout: float = 600.0, should_stop: Callable[[], bool] | None = None) -> float:
        """Wait (wait_for_service / wait_for_server) until every node answers; returns the seconds taken.

        Raises RosTransferError when a node exits first or the timeout passes."""
        from rclpy.action import ActionClient

        t0 = time.monotonic()
        deadline = t0 + timeout
        with ros_node("difftransfer_up", self.domain_id) as (node, _executor):
            for key in self.procs:
                for kind, name, typ in ready_endpoints(key):
                    client = ActionClient(node, typ, name) if kind == "action" else node.create_client(typ, name)
                    try:
                        while True:
                            self._died()
                            if should_stop is not None and should_stop():
                                raise KeyboardInterrupt
                            left = deadline - time.monotonic()
                            if left <= 0:
                                raise RosTransferError(
                                    f"{NODE_NAMES[key]}: {kind} {name} not ready after {timeout:g} s ({_env_hint()})")
                            ok = (client.wait_for_server(timeout_sec=min(1.0, left)) if kind == "action"
                                  else client.wait_for_service(timeout_sec=min(1.0, left)))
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


def start(nodes: Sequence[str] | None = None, params_file: str | Path | None = None, *,
          ros_args: Sequence[str] = (), env: dict[str, str] | None = None, log_dir: str | Path | None = None,
          ready_timeout: float | None = 600.0) -> NodeProcesses:
    """Start nodes (default: all three) as subprocesses; wait until ready unless ``ready_timeout`` is None.

    ``params_file`` defaults to the package's config/params.yaml. With ``log_dir`` each node's
    output goes to ``<log_dir>/<node>.log``, else to this process's stdout/stderr. ``env`` adds
    to the children's environment; a ROS_DOMAIN_ID there is also where readiness is checked.
    """
    keys = [node_key(n) for n in (nodes or ORDER)]
    keys = [k for k in ORDER if k in keys]
    params = Path(params_file) if params_file else default_params_file()
    if params is not None and not params.is_file():
        raise FileNotFoundError(f"parameter file {params} does not exist")
    procs: dict[str, subprocess.Popen] = {}
    logs: dict[str, Path | None] = {}
    for key in keys:
        cmd = [sys.executable, "-m", MODULES[key], "--ros-args"]
        if params is not None:
            cmd += ["--params-file", str(params)]
        cmd += list(ros_args)
        out: IO[bytes] | None = None
        logs[key] = None
        if log_dir is not None:
            Path(log_dir).mkdir(parents=True, exist_ok=True)
            logs[key] = Path(log_dir) / f"{NODE_NAMES[key]}.log"
            out = open(logs[key], "ab")  # noqa: SIM115 - the child keeps it
        # Own session: a terminal's Ctrl-C reaches only this process, which stops the nodes in
        # order. PARENT_PID_ENV makes each node die with this process (common.spin), with no
        # preexec_fn (unsafe after JAX or rclpy started threads).
        child_env = {**os.environ, **(env or {}), PARENT_PID_ENV: str(os.getpid())}
        procs[key] = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT if out else None, env=child_env,
                                      start_new_session=True)
        if out is not None:
            out.close()
    domain = (env or {}).get("ROS_DOMAIN_ID")
    group = NodeProcesses(procs, logs, int(domain) if domain not in (None, "") else None)
    if ready_timeout is not None:
        try:
            group.wait_ready(ready_timeout)
        except BaseException:
            group.stop()
            raise
    return group


def up(nodes: Sequence[str] | None = None, params_file: str | Path | None = None, *,
       ros_args: Sequence[str] = (), ready_timeout: float = 600.0, out: IO[str] | None = None) -> int:
    """``difftransfer up``: start the nodes, wait until ready, run until Ctrl-C/SIGTERM, stop them all.

    Returns the exit status: 0 after a signal, 1 when a node died or was not ready in time."""
    out = out or sys.stderr
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    group = start(nodes, params_file, ros_args=ros_args, ready_timeout=None)
    names = ", ".join(NODE_NAMES[k] for k in group.procs)
    code = 0
    try:
        try:
            seconds = group.wait_ready(ready_timeout, should_stop=stop.is_set)
        except KeyboardInterrupt:
            return 0
        except RosTransferError as exc:
            print(f"difftransfer up: {exc}", file=out, flush=True)
            code = 1
            return code
        print(f"difftransfer up: {names} ready in {seconds:.1f} s ({_env_hint()}); Ctrl-C stops them",
              file=out, flush=True)
        while not stop.wait(0.5):
            dead = group.exited()
            if dead:
                print(f"difftransfer up: {', '.join(f'{NODE_NAMES[k]} exited with code {c}' for k, c in dead.items())};"
                      " stopping the others", file=out, flush=True)
                code = 1
                break
        return code
    finally:
        codes = group.stop()
        print("difftransfer up: stopped " + ", ".join(f"{NODE_NAMES[k]} ({c})" for k, c in codes.items()),
              file=out, flush=True)
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def run_node(name: str, args: Sequence[str] | None = None) -> int:
    """``difftransfer run NODE [--ros-args ...]``: one node in this process; its exit status."""
    import importlib

    key = node_key(name)
    module = importlib.import_module(MODULES[key])
    return int(module.main([f"difftransfer-{key}-node", *(args or [])]))


# --------------------------------------------------------------------------- graph


def graph_info(timeout: float = 5.0, expect: Sequence[str] = (SIM_NODE, TRANSFER_NODE, PLANNER_NODE),
               include_hidden: bool = False) -> dict[str, Any]:
    """The ROS graph as seen from this machine: nodes, topics, services, actions (with types and
    the nodes that serve them). Waits up to ``timeout`` for the ``expect``ed nodes to be discovered."""
    from rclpy.action.graph import get_action_names_and_types, get_action_server_names_and_types_by_node
    from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

    def visible(name: str) -> bool:
        return include_hidden or not topic_or_service_is_hidden(name)

    with ros_node("difftransfer_graph") as (node, executor):
        own = node.get_fully_qualified_name()
        deadline = time.monotonic() + timeout
        while True:
            nodes = sorted(f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces())
            nodes = [n for n in nodes if n != own]
            found = all(f"/{e.strip('/')}" in nodes for e in expect)
            if found and all(node.get_service_names_and_types_by_node(e.strip("/"), "/") for e in expect):
                break
            if time.monotonic() >= deadline:
                break
            executor.spin_once(timeout_sec=0.1)  # graph events arrive while spinning
        services: dict[str, dict[str, Any]] = {}
        actions: dict[str, dict[str, Any]] = {}
        for full in nodes:
            ns, _, name = full.rpartition("/")
            ns = ns or "/"
            with contextlib.suppress(Exception):
                for srv, types in node.get_service_names_and_types_by_node(name, ns):
                    if visible(srv):
                        services.setdefault(srv, {"types": types, "nodes": []})["nodes"].append(full)
                for act, types in get_action_server_names_and_types_by_node(node, name, ns):
                    actions.setdefault(act, {"types": types, "servers": []})["servers"].append(full)
        for act, types in get_action_names_and_types(node):
            actions.setdefault(act, {"types": types, "servers": []})
        topics = {}
        for topic, types in node.get_topic_names_and_types():
            if visible(topic):
                topics[topic] = {"types": types, "publishers": node.count_publishers(topic),
                                 "subscribers": node.count_subscribers(topic)}
    return {"nodes": nodes, "topics": dict(sorted(topics.items())), "services": dict(sorted(services.items())),
            "actions": dict(sorted(actions.items())), "missing": [e for e in expect if f"/{e.strip('/')}" not in nodes]}


def format_graph(info: dict[str, Any]) -> str:
    lines = [f"nodes ({len(info['nodes'])}):"] + [f"  {n}" for n in info["nodes"]]
    lines.append(f"topics ({len(info['topics'])}):")
    lines += [f"  {t}  {', '.join(v['types'])}  ({v['publishers']} pub, {v['subscribers']} sub)"
              for t, v in info["topics"].items()]
    lines.append(f"services ({len(info['services'])}):")
    lines += [f"  {s}  {', '.join(v['types'])}  [{', '.join(v['nodes'])}]" for s, v in info["services"].items()]
    lines.append(f"actions ({len(info['actions'])}):")
    lines += [f"  {a}  {', '.join(v['types'])}  [{', '.join(v['servers']) or 'no server'}]"
              for a, v in info["actions"].items()]
    if info.get("missing"):
        lines.append(f"not found: {', '.join(info['missing'])} ({_env_hint()}; is `difftransfer up` running?)")
    return "\n".join(lines)


def graph(timeout: float = 5.0, include_hidden: bool = False) -> str:
    """``difftransfer graph``: the graph as text (nodes, topics, services, actions)."""
    return format_graph(graph_info(timeout, include_hidden=include_hidden))


# --------------------------------------------------------------------------- transfer via ROS


def _spin_until(executor: Any, future: Any, deadline: float | None) -> bool:
    while not future.done():
        left = None if deadline is None else deadline - time.monotonic()
        if left is not None and left <= 0:
            return False
        executor.spin_once(timeout_sec=0.2 if left is None else min(0.2, left))
    return True


def _call(node: Any, executor: Any, srv_type: Any, name: str, request: Any, timeout: float, wait: float) -> Any:
    client = node.create_client(srv_type, name)
    try:
        if not client.wait_for_service(timeout_sec=wait):
            return None
        future = client.call_async(request)
        return future.result() if _spin_until(executor, future, time.monotonic() + timeout) else None
    finally:
        client.destroy()


def _planner_config(node: Any, executor: Any, planner: str, wait: float) -> dict[str, Any] | None:
    """The planner's PathSearchConfig parameters (None when they cannot be read)."""
    from rcl_interfaces.srv import GetParameters

    from ros_difftransfer.nodes.planner_node import config_defaults

    names = list(config_defaults())
    response = _call(node, executor, GetParameters, f"{planner}/get_parameters", GetParameters.Request(names=names),
                     10.0, wait)
    if response is None or len(response.values) != len(names):
        return None
    from rclpy.parameter import parameter_value_to_python

    return {n: (list(v) if hasattr(v, "tolist") or isinstance(v, tuple) else v)
            for n, v in zip(names, (parameter_value_to_python(p) for p in response.values))}


def transfer_via_ros(task: str, delta: Sequence[float], method: str = "diff-transfer", seed: int = 0,
                     budget: int = 0, source_bag: str | None = "", timeout: float | None = 1800.0, *,
                     use_action: bool = False, on_hop: Callable[[Any], None] | None = None,
                     peer_wait: float = 10.0, planner: str = "/" + PLANNER_NODE, sim: str = "/" + SIM_NODE) -> dict:
    """Ask the running planner (``difftransfer up``) for a transfer; the JSON of ``RunResult.to_json()``.

    By service (TransferToDelta), or with ``use_action`` by the Transfer action, whose feedback
    goes to ``on_hop`` (a Transfer.Feedback per hop) and which is canceled on Ctrl-C.
    ``distance_mjx`` comes from the sim node's rollout of the returned actions, ``params`` and
    ``rollouts`` from the planner's parameters and hops (as the run computed them).
    Raises ValueError for a request the planner refuses as invalid, RosTransferError when the
    planner is missing, busy, fails or does not answer within ``timeout`` seconds (0/None: no limit).
    """
    import dataclasses

    from difftransfer_interfaces.action import Transfer
    from difftransfer_interfaces.srv import Rollout, TransferToDelta
    from rclpy.action import ActionClient

    from ros_difftransfer.nodes.convert import (
        STATUS_BUSY,
        STATUS_FAILED,
        STATUS_INVALID,
        STATUS_NAMES,
        f64,
        from_f64,
        hop_from_msg,
    )
    from ros_difftransfer.tasks import get_task

    fields = dict(task=task, delta_target=f64(delta), method=method or "", seed=int(seed), budget=int(budget or 0),
                  source_bag=str(source_bag or ""))
    deadline = time.monotonic() + timeout if timeout else None
    with ros_node("difftransfer_client") as (node, executor):
        if use_action:
            client = ActionClient(node, Transfer, f"{planner}/transfer")
            if not client.wait_for_server(timeout_sec=peer_wait):
                raise RosTransferError(f"no planner: action {planner}/transfer is not available after {peer_wait:g} s "
                                       f"({_env_hint()}); start the nodes with `difftransfer up`")
            sent = client.send_goal_async(Transfer.Goal(**fields),
                                          feedback_callback=(lambda fb: on_hop(fb.feedback)) if on_hop else None)
            if not _spin_until(executor, sent, deadline):
                raise RosTransferError(f"the planner did not accept the goal within {timeout:g} s")
            goal = sent.result()
            if not goal.accepted:
                raise RosTransferError("the planner rejected the goal")
            done = goal.get_result_async()
            try:
                finished = _spin_until(executor, done, deadline)
            except KeyboardInterrupt:
                cancel = goal.cancel_goal_async()
                _spin_until(executor, cancel, time.monotonic() + 5.0)
                raise
            if not finished:
                cancel = goal.cancel_goal_async()
                _spin_until(executor, cancel, time.monotonic() + 5.0)
                raise RosTransferError(f"the planner did not finish within {timeout:g} s; the goal was canceled")
            response = done.result().result
        else:
            client = node.create_client(TransferToDelta, f"{planner}/transfer_to_delta")
            if not client.wait_for_service(timeout_sec=peer_wait):
                raise RosTransferError(f"no planner: service {planner}/transfer_to_delta is not available after "
                                       f"{peer_wait:g} s ({_env_hint()}); start the nodes with `difftransfer up`")
            future = client.call_async(TransferToDelta.Request(**fields))
            if not _spin_until(executor, future, deadline):
                client.remove_pending_request(future)
                raise RosTransferError(f"the planner did not answer within {timeout:g} s")
            response = future.result()
        if response.status == STATUS_INVALID:
            raise ValueError(response.message)
        if response.status != 0 and not (response.status == STATUS_FAILED and response.actions.steps):
            raise RosTransferError(f"{STATUS_NAMES.get(response.status, response.status)}: {response.message}",
                                   response.status if response.status != STATUS_BUSY else STATUS_BUSY)
        spec = get_task(task)
        hops = [hop_from_msg(h) for h in response.path.hops]
        actions = from_f64(response.actions.actuator_targets).reshape(int(response.actions.steps), -1).copy()
        target = from_f64(response.path.delta_target).copy()
        rollout = _call(node, executor, Rollout, f"{sim}/rollout",
                        Rollout.Request(actions=_with_delta(response.actions, target)), 60.0, min(peer_wait, 5.0))
        distance_mjx = float(rollout.distance) if rollout is not None and rollout.success else math.nan
        values = _planner_config(node, executor, planner, min(peer_wait, 5.0))
    from ros_difftransfer.path_search import PathSearchConfig  # torch and JAX: only once answered
    from ros_difftransfer.result import HopLog, RunResult
    from ros_difftransfer.run import resolve_config

    config: dict[str, Any] = {}
    if values is not None:
        cfg = PathSearchConfig(**values)
        if budget:
            cfg = dataclasses.replace(cfg, budget=int(budget))
        config = resolve_config(spec, cfg, method or "diff-transfer").to_dict()
    result = RunResult(
        task=spec.name, method=method or "diff-transfer", seed=int(seed), delta_target=target,
        success=bool(response.success), iterations=int(response.iterations), subtasks=int(response.subtasks),
        rejected=sum(not h.accepted for h in hops), rollouts=sum(h.iterations + 1 for h in hops),
        distance=float(response.distance), distance_mjx=distance_mjx, distance_unit=response.distance_unit,
        wall_s=float(response.wall_s), reason=response.message.split("; ", 1)[0],
        hops=[HopLog(hop_index=h.hop_index, delta=h.delta, iterations=h.iterations, loss=h.loss, distance=h.distance,
                     accepted=h.accepted, q_value=h.q_value, depth=0) for h in hops],
        actions=actions, path=[from_f64(response.actions.delta).copy()], config=config,
        bag=Path(response.bag_path) if response.bag_path else None)
    return result.to_json()


def _with_delta(actions_msg: Any, delta: np.ndarray) -> Any:
    """A copy of an ActionSequence message labelled with Δs ``delta`` (to roll it out there)."""
    from difftransfer_interfaces.msg import ActionSequence

    from ros_difftransfer.nodes.convert import f64

    msg = ActionSequence()
    for name in ActionSequence.get_fields_and_field_types():
        setattr(msg, name, getattr(actions_msg, name))
    msg.delta = f64(delta)
    return msg
