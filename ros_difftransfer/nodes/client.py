"""Clients of the running nodes: short-lived helper nodes, and a transfer sent to the planner.

What the CLI (``transfer --via-ros``, ``demo``), the player, the supervisor and the benchmarks
share: :func:`ros_node` (a node in a private context, no signal handlers, so any program may
open one), :func:`spin_until` and :func:`call_service` (bounded waits on its executor), and
:func:`transfer_via_ros`, which asks the planner for a transfer and returns the same JSON object
as ``RunResult.to_json()``.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import rclpy
from difftransfer_interfaces.action import Transfer, TransferMany
from difftransfer_interfaces.srv import TransferToDelta
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion
from rclpy.action import ActionClient
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Header

from ros_difftransfer.nodes.messages import (
    STATUS_FAILED,
    STATUS_INVALID,
    STATUS_NAMES,
    STATUS_OK,
    f64,
    hop_from_msg,
    summary_from_msg,
)
from ros_difftransfer.nodes.peers import PeerError, PeerTimeout, ros_env_hint
from ros_difftransfer.nodes.spec import PLANNER
from ros_difftransfer.search.result import run_json

_counter = itertools.count()


@contextlib.contextmanager
def ros_node(
    name: str, domain_id: int | None = None, *, ros_args: Sequence[str] | None = None, unique: bool = True
) -> Iterator[tuple[Any, Any]]:
    """A short-lived node in a private context (no signal handlers), with its executor.

    ``domain_id`` None: ROS_DOMAIN_ID of this process. ``ros_args``: ``--ros-args ...`` for the
    context. ``unique``: suffix the name with the pid and a counter (a helper node), else use
    ``name`` as it is (a node that others look up by name)."""

    context = Context()
    args = None if ros_args is None else [name, *ros_args]
    rclpy.init(args=args, context=context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    node = executor = None
    try:
        node = rclpy.create_node(
            f"{name}_{os.getpid()}_{next(_counter)}" if unique else name,
            context=context,
            start_parameter_services=False,
            enable_rosout=False,
        )
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        yield node, executor
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=0)
        if node is not None:
            node.destroy_node()
        context.try_shutdown()


def spin_until(executor: Any, done: Callable[[], bool], deadline: float | None, step_s: float = 0.05) -> bool:
    """Spin ``executor`` until ``done()``; False when ``deadline`` (time.monotonic; None: none) passed first."""
    while not done():
        left = None if deadline is None else deadline - time.monotonic()
        if left is not None and left <= 0:
            return False
        executor.spin_once(timeout_sec=step_s if left is None else min(step_s, left))
    return True


def call_service(node: Any, executor: Any, srv_type: Any, name: str, request: Any, timeout: float, wait: float) -> Any:
    """Call service ``name`` from ``node``: the response, or None when the service did not appear
    within ``wait`` seconds or did not answer within ``timeout``."""
    client = node.create_client(srv_type, name)
    try:
        if not client.wait_for_service(timeout_sec=wait):
            return None
        future = client.call_async(request)
        return future.result() if spin_until(executor, future.done, time.monotonic() + timeout) else None
    finally:
        client.destroy()


def pose_stamped(frame: str, position: Sequence[float], orientation: Sequence[float]) -> Any:
    """A geometry_msgs/PoseStamped in `frame` (orientation x, y, z, w; stamp 0: "the latest")."""

    x, y, z = (float(v) for v in position)
    qx, qy, qz, qw = (float(v) for v in orientation)
    return PoseStamped(
        header=Header(frame_id=str(frame)),
        pose=Pose(position=Point(x=x, y=y, z=z), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw)),
    )


def transfer_via_ros(
    task: str,
    delta: Sequence[float],
    method: str = "diff-transfer",
    seed: int = 0,
    budget: int = 0,
    source_bag: str | None = "",
    timeout: float | None = 1800.0,
    *,
    use_action: bool = False,
    on_hop: Callable[[Any], None] | None = None,
    peer_wait: float = 10.0,
    planner: str = "/" + PLANNER.name,
    pose: tuple[str, Sequence[float], Sequence[float]] | None = None,
    shape: Mapping[str, float] | None = None,
) -> dict[str, Any]:
    """Ask the running planner (``difftransfer up``) for a transfer; the JSON of ``RunResult.to_json()``.

    The target is ``delta``, or with ``pose`` (frame, position, orientation x y z w) the object
    base's target pose, sent as a PoseStamped (``delta`` is then not sent); a shape task's target
    shape ``shape`` (parameter name -> value) goes in the shape fields, Δs alone in
    ``delta_target``.

    By service (TransferToDelta), or with ``use_action`` by the Transfer action, whose feedback
    goes to ``on_hop`` (a Transfer.Feedback per hop) and which is canceled on Ctrl-C. The JSON is
    made from the answer's summary and path alone (:func:`ros_difftransfer.search.result.run_json`).
    Raises ValueError for a request the planner refuses as invalid, PeerTimeout when the planner
    is missing or does not answer within ``timeout`` seconds (0/None: no limit), PeerError when
    it is busy or fails.
    """

    fields = dict(
        task=task,
        delta_target=f64([] if pose is not None else (list(delta)[:6] if shape else delta)),
        method=method or "",
        seed=int(seed),
        budget=int(budget or 0),
        source_bag=str(source_bag or ""),
        shape_names=list(shape or {}),
        shape_values=f64(list((shape or {}).values())),
    )
    if pose is not None:
        fields["target_pose"] = pose_stamped(*pose)
    deadline = time.monotonic() + timeout if timeout else None
    with ros_node("difftransfer_client") as (node, executor):
        if use_action:
            client = ActionClient(node, Transfer, f"{planner}/transfer")
            if not client.wait_for_server(timeout_sec=peer_wait):
                raise PeerTimeout(
                    f"no planner: action {planner}/transfer is not available after {peer_wait:g} s "
                    f"({ros_env_hint()}); start the nodes with `difftransfer up`"
                )
            response = _goal_result(executor, client, Transfer.Goal(**fields), on_hop, deadline, timeout)
        else:
            client = node.create_client(TransferToDelta, f"{planner}/transfer_to_delta")
            if not client.wait_for_service(timeout_sec=peer_wait):
                raise PeerTimeout(
                    f"no planner: service {planner}/transfer_to_delta is not available after "
                    f"{peer_wait:g} s ({ros_env_hint()}); start the nodes with `difftransfer up`"
                )
            future = client.call_async(TransferToDelta.Request(**fields))
            if not spin_until(executor, future.done, deadline):
                client.remove_pending_request(future)
                raise PeerTimeout(f"the planner did not answer within {timeout:g} s")
            response = future.result()
    if response.status == STATUS_INVALID:
        raise ValueError(response.message)
    if response.status != STATUS_OK and not (response.status == STATUS_FAILED and response.summary.task):
        raise PeerError(
            f"{STATUS_NAMES.get(response.status, response.status)}: {response.message}", int(response.status)
        )
    return run_json(
        summary_from_msg(response.summary), [hop_from_msg(h) for h in response.path.hops], response.bag_path
    )


def _goal_result(
    executor: Any,
    client: Any,
    goal: Any,
    on_feedback: Callable[[Any], None] | None,
    deadline: float | None,
    timeout: float | None,
) -> Any:
    """Send `goal` to the planner's action `client`, feed its feedback to `on_feedback`, and
    return its result; the goal is canceled on Ctrl-C or when `deadline` passes (PeerTimeout)."""
    sent = client.send_goal_async(
        goal, feedback_callback=(lambda fb: on_feedback(fb.feedback)) if on_feedback else None
    )
    if not spin_until(executor, sent.done, deadline):
        raise PeerTimeout(f"the planner did not accept the goal within {timeout:g} s")
    handle = sent.result()
    if not handle.accepted:
        raise PeerError("the planner rejected the goal")
    done = handle.get_result_async()
    try:
        finished = spin_until(executor, done.done, deadline)
    except KeyboardInterrupt:
        spin_until(executor, handle.cancel_goal_async().done, time.monotonic() + 5.0)
        raise
    if not finished:
        spin_until(executor, handle.cancel_goal_async().done, time.monotonic() + 5.0)
        raise PeerTimeout(f"the planner did not finish within {timeout:g} s; the goal was canceled")
    return done.result().result


def transfer_many_via_ros(
    task: str,
    targets: Sequence[Sequence[float]],
    method: str = "",
    seed: int = 0,
    budget: int = 0,
    parallel_candidates: int = 0,
    timeout: float | None = 7200.0,
    *,
    on_done: Callable[[int, dict[str, Any] | None, str | None], None] | None = None,
    on_feedback: Callable[[Any], None] | None = None,
    peer_wait: float = 10.0,
    planner: str = "/" + PLANNER.name,
    poses: Sequence[tuple[str, Sequence[float], Sequence[float]]] = (),
    source_bag: str = "",
    shape_names: Sequence[str] = (),
) -> dict[str, Any]:
    """Ask the running planner for transfers to many targets (the TransferMany action).

    With ``shape_names`` (a shape task's parameters), each target is Δs then those parameters'
    values: Δs goes in ``targets``, the rest in ``shapes``.

    `on_feedback` gets every feedback message (a hop of a target, or a target's end); once the
    goal ends, `on_done(index, json, error)` gets each target's JSON (``RunResult.to_json()``'s
    object) or its error, in order. Returns {targets, successes, wall_s, calls,
    targets_per_minute}. With ``poses`` (frame, position, orientation each), the targets are sent
    as PoseStamped and ``targets`` must be empty; ``source_bag`` is a demonstration bag on the
    planner's machine to start from. Raises as :func:`transfer_via_ros` does."""

    k = len(shape_names)
    flat = [float(v) for t in targets for v in (list(t)[:6] if k else t)]
    shapes = [float(v) for t in targets for v in list(t)[6 : 6 + k]] if k else []
    goal = TransferMany.Goal(
        shape_names=list(shape_names),
        shapes=f64(shapes),
        task=task,
        targets=f64(flat),
        method=method or "",
        seed=int(seed),
        budget=int(budget or 0),
        parallel_candidates=int(parallel_candidates or 0),
        target_poses=[pose_stamped(*p) for p in poses],
        source_bag=str(source_bag or ""),
    )
    deadline = time.monotonic() + timeout if timeout else None
    with ros_node("difftransfer_client") as (node, executor):
        client = ActionClient(node, TransferMany, f"{planner}/transfer_many")
        if not client.wait_for_server(timeout_sec=peer_wait):
            raise PeerTimeout(
                f"no planner: action {planner}/transfer_many is not available after {peer_wait:g} s "
                f"({ros_env_hint()}); start the nodes with `difftransfer up`"
            )
        result = _goal_result(executor, client, goal, on_feedback, deadline, timeout)
    if result.status == STATUS_INVALID:
        raise ValueError(result.message)
    if result.status != STATUS_OK and not result.summaries:
        raise PeerError(f"{STATUS_NAMES.get(result.status, result.status)}: {result.message}", int(result.status))
    for i, (summary, path, bag, error) in enumerate(
        zip(result.summaries, result.paths, result.bag_paths, result.errors, strict=True)
    ):
        if on_done is None:
            continue
        if summary.task:
            on_done(i, run_json(summary_from_msg(summary), [hop_from_msg(h) for h in path.hops], bag), None)
        else:
            on_done(i, None, error or "no result")
    wall = float(result.wall_s)
    n = len(result.summaries)
    return {
        "targets": n,
        "successes": int(result.reached),
        "wall_s": wall,
        "calls": int(result.batched_calls),
        "targets_per_minute": 60.0 * n / wall if wall > 0 else float("nan"),
    }
