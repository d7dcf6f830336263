"""Malformed requests over real DDS: every service and the action refuse them, no node falls over.

A property-based fuzz (hypothesis) sends at least MIN_REQUESTS generated requests to the
session's three node processes (conftest.py): each is a valid request with exactly one field
made invalid (an unknown or 100 kB task name, Δs of the wrong length, NaN or out of bounds,
wrong sizes, a foreign scene, NaN learning rates, negative seeds, paths that are not bags, ...).
Each must be answered with STATUS_INVALID, ``success`` false and a message that names the
field and stays short; afterwards every node process is alive and still serves. Examples are
derandomized (the same corpus on every run, so CI is stable), and none can be valid: a valid
request would start real work. Then the cases the issue names one by one: the long-path
source_bag, a source_bag that is not a bag, and actions made for another scene.
"""

from __future__ import annotations

import functools
import math
import time
from collections import Counter
from typing import Any

import numpy as np
import pytest
from ros_support import NEAR, REPO, SKIP_REASON, TASK, RosClient

pytestmark = pytest.mark.ros
if SKIP_REASON:
    pytest.skip(SKIP_REASON, allow_module_level=True)

from action_msgs.msg import GoalStatus  # noqa: E402
from difftransfer_interfaces.action import Transfer  # noqa: E402
from difftransfer_interfaces.srv import Rollout, RolloutGrad, TransferStep, TransferToDelta  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402

from ros_difftransfer.engine.scene import scene_facts  # noqa: E402
from ros_difftransfer.methods import method_names  # noqa: E402
from ros_difftransfer.nodes.messages import STATUS_FAILED, STATUS_INVALID, STATUS_OK, f64, record_to_msg  # noqa: E402
from ros_difftransfer.tasks import ROBOT_HOME, ROBOT_JOINTS, TASK_NAMES, get_task  # noqa: E402

SIM, TRANSFER, PLANNER = "/difftransfer_sim", "/difftransfer_transfer", "/difftransfer_planner"
#: The issue's bar: at least this many generated malformed requests over the five endpoints.
MIN_REQUESTS = 500
#: Generated requests per endpoint (5 x 110 = 550).
PER_ENDPOINT = 110
#: A refusal echoes at most tasks.types.ECHO_LIMIT characters of a value; whole messages stay below this.
MESSAGE_BOUND = 1000
#: Seconds for one refusal (they take milliseconds; the margin is for a loaded 2-core machine).
ANSWER_S = 30.0

TASK_INFO = get_task(TASK)
LOW, HIGH = TASK_INFO.bounds
T, M = TASK_INFO.steps, len(ROBOT_JOINTS)
FACTS = scene_facts(get_task(TASK))
FUZZ = settings(
    max_examples=PER_ENDPOINT,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large],
)


@functools.cache
def source():
    from ros_difftransfer.engine.demos import load_source

    return load_source(TASK_INFO)


# --------------------------------------------------------------------------- strategies of bad values

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
nonfinite = st.sampled_from([math.nan, math.inf, -math.inf])
bad_task = st.one_of(
    st.text(max_size=40),
    st.integers(256, 100_000).map(lambda n: "t" * n),
    st.sampled_from(["open_fridge", "CLOSE_GRILL", " close_grill", "close_grill\n"]),
).filter(lambda name: name not in TASK_NAMES)


def _out_of_bounds(i: int) -> st.SearchStrategy[list[float]]:
    outside = st.one_of(
        st.floats(max_value=float(LOW[i]) - 1e-6, allow_nan=False, allow_infinity=False),
        st.floats(min_value=float(HIGH[i]) + 1e-6, allow_nan=False, allow_infinity=False),
    )
    return outside.map(lambda x: [x if j == i else NEAR[j] for j in range(6)])


bad_delta = st.one_of(
    st.lists(finite, max_size=20).filter(lambda v: len(v) != 6),
    st.tuples(st.integers(0, 5), nonfinite).map(lambda p: [p[1] if j == p[0] else NEAR[j] for j in range(6)]),
    st.integers(0, 5).flatmap(_out_of_bounds),
)
bad_scene_file = st.one_of(
    st.text(max_size=60),
    st.sampled_from(["/etc/passwd", "open_door.xml", "../close_grill.xml"]),
    st.integers(300, 50_000).map(lambda n: "s" * n),
).filter(lambda v: v not in ("", TASK_INFO.scene))
bad_sha = st.one_of(st.text(max_size=64), st.just("0" * 64), st.just(FACTS.sha256.upper())).filter(
    lambda v: v not in ("", FACTS.sha256)
)
bad_dt = st.one_of(nonfinite, finite, st.sampled_from([-1.0, 1e9, 0.02, 0.005])).filter(
    lambda v: v != 0.0 and not math.isclose(v, FACTS.control_dt, rel_tol=1e-9, abs_tol=0.0)
)
bad_names = st.lists(st.text(max_size=20), min_size=1, max_size=10).filter(lambda v: v != list(ROBOT_JOINTS))
bad_sizes = st.tuples(st.integers(0, 2**32 - 1), st.integers(0, 3 * T * M)).filter(
    lambda p: not (p[0] == T and p[1] == T * M)
)
bad_qpos = st.lists(finite, min_size=1, max_size=10).filter(
    lambda v: not (len(v) == M and np.allclose(v, ROBOT_HOME, atol=1e-9))
)
bad_qvel = st.lists(finite, min_size=1, max_size=10).filter(lambda v: len(v) != M or any(x != 0 for x in v))
bad_rate = st.one_of(nonfinite, st.floats(max_value=-1e-300, allow_nan=False))
bad_path = st.one_of(
    st.sampled_from(
        [
            "/etc/passwd",
            "/dev/null",
            "/tmp",
            "/",
            "/proc/self/status",
            "/no/such/bag",
            str(REPO / "bags" / "open_door_source"),
            str(REPO / "README.md"),
            "/tmp/" + "a" * 300,
        ]
    ),
    st.integers(256, 100_000).map(lambda n: "/tmp/" + "p" * n),
    st.text(min_size=1, max_size=80).map(lambda v: "/nonexistent/" + v),
)


def _sequence_change(what: str) -> st.SearchStrategy[tuple[str, Any]]:
    """One corrupted field of an ActionSequence: (field path for the message, setter)."""

    def setter(name: str):
        return lambda value: (f"{what}.{name}", {name: value})

    def sizes(pair: tuple[int, int]):
        return f"{what}.actuator_targets", {"steps": pair[0], "actuator_targets": f64(np.zeros(pair[1]))}

    def nonfinite_at(pair: tuple[int, float]):
        values = source().actuator_targets.reshape(-1).copy()
        values[pair[0]] = pair[1]
        return f"{what}.actuator_targets", {"actuator_targets": f64(values)}

    return st.one_of(
        bad_task.map(setter("task")),
        bad_scene_file.map(setter("scene_file")),
        bad_sha.map(setter("scene_sha256")),
        bad_dt.map(setter("control_dt")),
        bad_delta.map(lambda v: (f"{what}.delta", {"delta": f64(v)})),
        bad_names.map(setter("joint_names")),
        bad_sizes.map(sizes),
        st.tuples(st.integers(0, T * M - 1), nonfinite).map(nonfinite_at),
        bad_qpos.map(lambda v: (f"{what}.initial_qpos", {"initial_qpos": f64(v)})),
        bad_qvel.map(lambda v: (f"{what}.initial_qvel", {"initial_qvel": f64(v)})),
    )


def _sequence(changes: dict[str, Any]):
    msg = record_to_msg(source())
    for name, value in changes.items():
        setattr(msg, name, value)
    return msg


# --------------------------------------------------------------------------- requests


def rollout_requests() -> st.SearchStrategy[tuple[str, Any]]:
    return st.tuples(_sequence_change("actions"), st.booleans()).map(
        lambda p: (p[0][0], Rollout.Request(actions=_sequence(p[0][1]), publish_joint_states=p[1]))
    )


def rollout_grad_requests() -> st.SearchStrategy[tuple[str, Any]]:
    def request(field: str, **changes: Any) -> tuple[str, Any]:
        fields = dict(task=TASK, batch=1, steps=T, actuator_targets=f64(source().actuator_targets), deltas=f64(NEAR))
        return field, RolloutGrad.Request(**{**fields, **changes})

    return st.one_of(
        bad_task.map(lambda v: request("task", task=v)),
        st.one_of(st.just(0), st.integers(2, 2**32 - 1)).map(
            lambda v: request("batch" if v == 0 else "actuator_targets", batch=v)
        ),
        st.integers(0, 2**32 - 1).filter(lambda v: v != T).map(lambda v: request("steps", steps=v)),
        st.integers(0, 3 * T * M)
        .filter(lambda n: n != T * M)
        .map(lambda n: request("actuator_targets", actuator_targets=f64(np.zeros(n)))),
        st.tuples(st.integers(0, T * M - 1), nonfinite).map(
            lambda p: request(
                "actuator_targets",
                actuator_targets=f64(np.where(np.arange(T * M) == p[0], p[1], source().actuator_targets.reshape(-1))),
            )
        ),
        st.lists(finite, max_size=20).filter(lambda v: len(v) != 6).map(lambda v: request("deltas", deltas=f64(v))),
        bad_delta.filter(lambda v: len(v) == 6).map(lambda v: request("deltas[0]", deltas=f64(v))),
    )


def transfer_step_requests() -> st.SearchStrategy[tuple[str, Any]]:
    def request(field: str, **changes: Any) -> tuple[str, Any]:
        fields = dict(
            initial=record_to_msg(source()), delta_next=f64(NEAR), n_epoch=5, learning_rate=0.0, eps_t=0.0, knots=0
        )
        return field, TransferStep.Request(**{**fields, **changes})

    return st.one_of(
        _sequence_change("initial").map(lambda p: request(p[0], initial=_sequence(p[1]))),
        bad_delta.map(lambda v: request("delta_next", delta_next=f64(v))),
        bad_rate.map(lambda v: request("learning_rate", learning_rate=v)),
        bad_rate.map(lambda v: request("eps_t", eps_t=v)),
        st.just(1).map(lambda v: request("knots", knots=v)),
    )


def transfer_fields() -> st.SearchStrategy[tuple[str, dict[str, Any]]]:
    """(field, TransferToDelta / Transfer goal fields) with that one field invalid."""

    def fields(field: str, **changes: Any) -> tuple[str, dict[str, Any]]:
        base = dict(task=TASK, delta_target=f64(NEAR), method="direct", seed=0, budget=0, source_bag="")
        return field, {**base, **changes}

    return st.one_of(
        bad_task.filter(lambda v: v != "").map(lambda v: fields("task", task=v)),
        st.just("").map(lambda v: fields("task", task=v)),
        bad_delta.map(lambda v: fields("delta_target", delta_target=f64(v))),
        st.text(min_size=1, max_size=40)
        .filter(lambda v: v not in method_names())
        .map(lambda v: fields("method", method=v)),
        st.integers(-(2**63), -1).map(lambda v: fields("seed", seed=v)),
        bad_path.map(lambda v: fields("source_bag", source_bag=v)),
    )


# --------------------------------------------------------------------------- the fuzz


def _check(field: str, status: int, success: bool, message: str, counts: Counter, endpoint: str) -> None:
    counts[endpoint] += 1
    assert status == STATUS_INVALID and not success, (endpoint, field, status, message[:500])
    assert field in message, f"{endpoint}: the refusal does not name {field}: {message[:500]}"
    assert len(message) <= MESSAGE_BOUND, f"{endpoint}: a {len(message)}-character message for {field}"


def test_fuzzed_malformed_requests_are_refused_and_every_node_survives(ros: RosClient, ros_nodes) -> None:
    counts: Counter = Counter()
    services = (
        (f"{SIM}/rollout", Rollout, rollout_requests()),
        (f"{SIM}/rollout_grad", RolloutGrad, rollout_grad_requests()),
        (f"{TRANSFER}/transfer_step", TransferStep, transfer_step_requests()),
        (
            f"{PLANNER}/transfer_to_delta",
            TransferToDelta,
            transfer_fields().map(lambda p: (p[0], TransferToDelta.Request(**p[1]))),
        ),
    )
    t0 = time.monotonic()

    def fuzz(name: str, srv: Any, requests: st.SearchStrategy[tuple[str, Any]]):
        @FUZZ
        @given(requests)
        def run(case: tuple[str, Any]) -> None:
            field, request = case
            response = ros.call(srv, name, request, timeout=ANSWER_S)
            _check(field, response.status, response.success, response.message, counts, name)

        return run

    for name, srv, requests in services:
        fuzz(name, srv, requests)()

    action = ActionClient(ros.node, Transfer, f"{PLANNER}/transfer")
    assert action.wait_for_server(timeout_sec=30.0)

    @FUZZ
    @given(transfer_fields())
    def fuzz_action(case: tuple[str, dict[str, Any]]) -> None:
        field, fields = case
        handle = ros.wait(action.send_goal_async(Transfer.Goal(**fields)), ANSWER_S)
        assert handle.accepted
        wrapped = ros.wait(handle.get_result_async(), ANSWER_S)
        assert wrapped.status == GoalStatus.STATUS_ABORTED, (field, wrapped.status)
        _check(
            field, wrapped.result.status, wrapped.result.success, wrapped.result.message, counts, f"{PLANNER}/transfer"
        )

    fuzz_action()
    total = sum(counts.values())
    print(f"fuzz: {total} malformed requests ({dict(counts)}) refused in {time.monotonic() - t0:.1f} s")
    assert total >= MIN_REQUESTS and len(counts) == 5
    _every_node_serves(ros, ros_nodes)


def _every_node_serves(ros: RosClient, ros_nodes) -> None:
    """Every node process is alive and answers a good request."""
    assert not ros_nodes.exited(), {k: ros_nodes.log_tail(k) for k in ros_nodes.exited()}
    response = ros.call(Rollout, f"{SIM}/rollout", Rollout.Request(actions=record_to_msg(source())), timeout=120.0)
    assert response.success and response.status == STATUS_OK, response.message
    response = ros.call(
        TransferStep,
        f"{TRANSFER}/transfer_step",
        TransferStep.Request(initial=record_to_msg(source()), delta_next=f64(NEAR), n_epoch=1),
        timeout=120.0,
    )
    assert response.status == STATUS_OK, response.message
    response = ros.call(
        TransferToDelta,
        f"{PLANNER}/transfer_to_delta",
        TransferToDelta.Request(task=TASK, delta_target=f64(NEAR), method="direct", budget=1),
        timeout=300.0,
    )
    assert response.status in (STATUS_OK, STATUS_FAILED) and response.summary.task == TASK, response.message


# --------------------------------------------------------------------------- the cases


LONG_PATH = "/tmp/" + "a" * 300  # one component over 255 bytes: Path.exists() raises ENAMETOOLONG


def test_a_long_source_bag_path_is_refused_by_service_and_action(ros: RosClient, ros_nodes) -> None:
    request = TransferToDelta.Request(task=TASK, delta_target=f64(NEAR), source_bag=LONG_PATH)
    response = ros.call(TransferToDelta, f"{PLANNER}/transfer_to_delta", request, timeout=ANSWER_S)
    assert not response.success and response.status == STATUS_INVALID, response.message
    assert response.message.startswith("transfer refused: source_bag: ") and "File name too long" in response.message
    assert len(response.message) < 2 * len(LONG_PATH), response.message
    action = ActionClient(ros.node, Transfer, f"{PLANNER}/transfer")
    assert action.wait_for_server(timeout_sec=30.0)
    handle = ros.wait(
        action.send_goal_async(Transfer.Goal(task=TASK, delta_target=f64(NEAR), source_bag=LONG_PATH)), ANSWER_S
    )
    wrapped = ros.wait(handle.get_result_async(), ANSWER_S)
    assert wrapped.status == GoalStatus.STATUS_ABORTED
    assert wrapped.result.status == STATUS_INVALID and not wrapped.result.success
    assert "source_bag" in wrapped.result.message and "File name too long" in wrapped.result.message
    assert not ros_nodes.exited()


@pytest.mark.parametrize(
    "path, fragment",
    [
        ("/etc/passwd", "not an .mcap file"),
        ("/tmp", "not a rosbag2 MCAP bag"),
        ("/dev/null", "not a rosbag2 MCAP bag"),
        (str(REPO / "bags" / "open_door_source"), "holds actions for task 'open_door'"),
        ("/tmp/" + "x" * 100_000, "File name too long"),
    ],
)
def test_a_source_bag_that_is_not_a_bag_is_invalid_and_not_echoed_whole(
    ros: RosClient, path: str, fragment: str
) -> None:
    request = TransferToDelta.Request(task=TASK, delta_target=f64(NEAR), source_bag=path)
    response = ros.call(TransferToDelta, f"{PLANNER}/transfer_to_delta", request, timeout=ANSWER_S)
    assert response.status == STATUS_INVALID and fragment in response.message, response.message
    assert len(response.message) <= MESSAGE_BOUND


@pytest.mark.parametrize(
    "change, fragment",
    [
        ({"control_dt": math.nan}, "actions.control_dt"),
        ({"control_dt": -1.0}, "actions.control_dt"),
        ({"control_dt": 1e9}, "actions.control_dt"),
        ({"scene_file": "/etc/passwd"}, "actions.scene_file"),
        ({"scene_sha256": "0" * 64}, "actions.scene_sha256"),
    ],
)
def test_actions_for_another_scene_are_refused(ros: RosClient, change: dict, fragment: str) -> None:
    response = ros.call(Rollout, f"{SIM}/rollout", Rollout.Request(actions=_sequence(change)), timeout=ANSWER_S)
    assert not response.success and response.status == STATUS_INVALID and fragment in response.message, response.message
    initial = _sequence(change)
    response = ros.call(
        TransferStep,
        f"{TRANSFER}/transfer_step",
        TransferStep.Request(initial=initial, delta_next=f64(NEAR)),
        timeout=ANSWER_S,
    )
    assert response.status == STATUS_INVALID and fragment.replace("actions", "initial") in response.message, (
        response.message
    )
