"""What a node answers: every service callback guarded, so whatever it raises becomes a refusal
(STATUS_INVALID for bad input, STATUS_FAILED otherwise) with a message, and the node keeps serving."""

from __future__ import annotations

import functools
import inspect
import time
import traceback
from collections.abc import Callable
from typing import Any

from rclpy.node import Node

from ros_difftransfer.nodes.messages import STATUS_CANCELED, STATUS_FAILED, STATUS_INVALID, STATUS_OK
from ros_difftransfer.nodes.peers import PeerError

#: Longest ``message`` a guarded callback answers with (echoed values are cut shorter: convert.short).
MESSAGE_LIMIT = 2000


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


def finish_goal(goal_handle: Any, status: int, logger: Any) -> None:
    """Move an action goal to its terminal state by its result's `status`: CANCELED, SUCCEEDED (OK)
    or ABORTED. A cancel accepted by the server's cancel callback puts the goal in CANCELING just
    after that callback returns: wait for it, so that it ends CANCELED."""
    try:
        if status == STATUS_CANCELED:
            deadline = time.monotonic() + 2.0
            while not goal_handle.is_cancel_requested and time.monotonic() < deadline:
                time.sleep(0.005)
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif status == STATUS_OK:
            goal_handle.succeed()
        else:
            goal_handle.abort()
    except Exception as exc:  # noqa: BLE001 - the client then sees the goal aborted
        logger.error(f"could not end the goal: {type(exc).__name__}: {exc}")
