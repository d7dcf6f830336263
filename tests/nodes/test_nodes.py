"""The three nodes over real DDS, each its own process (see conftest.py for the set-up).

Transfers by service and by action succeed; feedback arrives per hop; cancel stops a job
within CANCEL_BOUND_S; results equal the in-process library's for the same seed; bad
requests are refused (STATUS_INVALID) and the next good one succeeds; a second request
while one runs is refused with STATUS_BUSY; a missing peer gives a clear timeout message.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from ros_support import FAR, LINE, NEAR, OTHER_DOMAIN_ID, SKIP_REASON, TASK, TEST_PLANNER, RosClient

pytestmark = pytest.mark.ros
if SKIP_REASON:
    pytest.skip(SKIP_REASON, allow_module_level=True)

from difftransfer_interfaces.action import Transfer  # noqa: E402
from difftransfer_interfaces.msg import PathHop, TransferPath  # noqa: E402
from difftransfer_interfaces.srv import Rollout, RolloutGrad, TransferStep, TransferToDelta  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from ros_difftransfer.nodes.messages import (  # noqa: E402
    STATUS_BUSY,
    STATUS_CANCELED,
    STATUS_FAILED,
    STATUS_INVALID,
    STATUS_OK,
    f64,
    from_f64,
    record_to_msg,
)
from ros_difftransfer.tasks import ROBOT_JOINTS, get_task  # noqa: E402

SIM, TRANSFER, PLANNER = "/difftransfer_sim", "/difftransfer_transfer", "/difftransfer_planner"
#: A goal canceled in the middle of a hop ends within this many seconds (one gradient, one
#: judging rollout and the messages, with margin for a loaded 2-core machine; about 1 s measured).
CANCEL_BOUND_S = 5.0
#: A request while a transfer runs is refused within this many seconds.
BUSY_BOUND_S = 5.0


def source():
    from ros_difftransfer.engine.demos import load_source

    return load_source(get_task(TASK))


def sim():
    from ros_difftransfer.sim.simulator import get_simulator

    return get_simulator(get_task(TASK))


def config(**changes):
    from ros_difftransfer.search.config import PathSearchConfig

    return PathSearchConfig(**{**TEST_PLANNER, **changes})


def transfer_request(delta=NEAR, method="diff-transfer", seed=0, budget=0, task=TASK, source_bag=""):
    return TransferToDelta.Request(
        task=task, delta_target=f64(delta), method=method, seed=seed, budget=budget, source_bag=source_bag
    )


def send_goal(ros: RosClient, goal, feedback: list | None = None, timeout: float = 60.0):
    from rclpy.action import ActionClient

    client = ActionClient(ros.node, Transfer, f"{PLANNER}/transfer")
    assert client.wait_for_server(timeout_sec=30.0)
    handle = ros.wait(
        client.send_goal_async(
            goal, feedback_callback=(lambda m: feedback.append(m.feedback)) if feedback is not None else None
        ),
        timeout,
    )
    assert handle.accepted
    return handle


def same(a, b) -> bool:
    """Equal, NaN == NaN, recursively through dicts and lists."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


# --------------------------------------------------------------------------- graph


def test_graph_lists_nodes_topics_services_and_actions(ros_nodes):
    from ros_difftransfer.nodes.graph import format_graph, graph_info

    info = graph_info(timeout=20.0)
    assert not info["missing"]
    assert {SIM, TRANSFER, PLANNER} <= set(info["nodes"])
    for name, node in (
        (f"{SIM}/rollout", SIM),
        (f"{SIM}/rollout_grad", SIM),
        (f"{TRANSFER}/transfer_step", TRANSFER),
        (f"{TRANSFER}/cancel", TRANSFER),
        (f"{PLANNER}/transfer_to_delta", PLANNER),
    ):
        assert node in info["services"][name]["nodes"], name
    assert info["services"][f"{PLANNER}/transfer_to_delta"]["types"] == ["difftransfer_interfaces/srv/TransferToDelta"]
    assert info["actions"][f"{PLANNER}/transfer"] == {
        "types": ["difftransfer_interfaces/action/Transfer"],
        "servers": [PLANNER],
    }
    assert info["topics"][f"{PLANNER}/path"]["types"] == ["difftransfer_interfaces/msg/TransferPath"]
    assert info["topics"][f"{PLANNER}/progress"]["types"] == ["difftransfer_interfaces/msg/PathHop"]
    assert info["topics"]["/joint_states"]["types"] == ["sensor_msgs/msg/JointState"]
    text = format_graph(info)
    assert f"{PLANNER}/transfer  difftransfer_interfaces/action/Transfer  [{PLANNER}]" in text
    assert "not found" not in text


# --------------------------------------------------------------------------- sim node


def test_rollout_equals_library_and_publishes_joint_states(ros):
    from ros_difftransfer.engine.replay import replay

    src = source()
    states = ros.subscribe(JointState, "/joint_states", 200)
    ros.wait_for(lambda: ros.node.count_publishers("/joint_states") >= 1, 10.0, "the sim node's publisher matched")
    response = ros.call(
        Rollout, f"{SIM}/rollout", Rollout.Request(actions=record_to_msg(src), publish_joint_states=True)
    )
    assert response.success and response.status == STATUS_OK, response.message
    local = sim().rollout(src.actuator_targets, np.zeros(6))
    assert response.loss == local.loss
    assert np.array_equal(from_f64(response.object_joint), local.object_joint)
    assert np.array_equal(from_f64(response.robot_qpos).reshape(local.robot_qpos.shape), local.robot_qpos)
    assert response.task_success and response.distance <= get_task(TASK).success_threshold
    T = get_task(TASK).steps
    ros.wait_for(lambda: len(states) >= T, 20.0, f"{T} joint states")
    assert list(states[-1].name) == [*ROBOT_JOINTS, get_task(TASK).object_joint]
    assert states[-1].position[-1] == replay(get_task(TASK), src.actuator_targets, np.zeros(6)).object_joint[-1]


def test_rollout_grad_equals_library(ros):
    src = source()
    request = RolloutGrad.Request(
        task=TASK, batch=1, steps=src.steps, actuator_targets=f64(src.actuator_targets), deltas=f64(NEAR)
    )
    response = ros.call(RolloutGrad, f"{SIM}/rollout_grad", request)
    assert response.success and response.status == STATUS_OK, response.message
    loss, grad, _ = sim().value_and_grad(src.actuator_targets, np.array(NEAR))
    assert from_f64(response.losses).tolist() == [loss]
    assert np.array_equal(from_f64(response.gradients).reshape(grad.shape), grad)
    assert list(response.nonfinite) == []


@pytest.mark.slow
def test_batched_rollout_grad_equals_library(ros):
    """B = 2 uses the vmapped gradient (its compile costs about a minute in each process: slow)."""
    src = source()
    actions = np.stack([src.actuator_targets, src.actuator_targets + 0.01])
    deltas = np.array([NEAR, LINE])
    request = RolloutGrad.Request(
        task=TASK, batch=2, steps=src.steps, actuator_targets=f64(actions), deltas=f64(deltas)
    )
    response = ros.call(RolloutGrad, f"{SIM}/rollout_grad", request, timeout=600.0)
    assert response.success and response.status == STATUS_OK, response.message
    losses, grads = sim().value_and_grad_batch(actions, deltas)
    assert np.array_equal(from_f64(response.losses), losses)
    assert np.array_equal(from_f64(response.gradients).reshape(grads.shape), grads)


# --------------------------------------------------------------------------- transfer node


def test_transfer_step_service_equals_library(ros):
    from ros_difftransfer.sim.transfer_step import transfer_step

    src = source()
    request = TransferStep.Request(
        initial=record_to_msg(src), delta_next=f64(LINE), n_epoch=5, learning_rate=0.01, eps_t=1.0
    )
    response = ros.call(TransferStep, f"{TRANSFER}/transfer_step", request)
    assert response.status == STATUS_OK, response.message
    local = transfer_step(sim(), src.actuator_targets, np.array(LINE), n_epoch=5, learning_rate=0.01, eps_t=1.0)
    assert (response.success, response.iterations, response.loss, response.distance) == (
        local.success,
        local.iterations,
        local.loss,
        local.distance,
    )
    assert np.array_equal(from_f64(response.actions.actuator_targets).reshape(local.actions.shape), local.actions)
    assert from_f64(response.actions.delta).tolist() == LINE
    assert response.message.startswith(local.reason)


# --------------------------------------------------------------------------- planner node


def test_transfer_by_service_succeeds_and_equals_library(ros, ros_nodes):
    """Method direct (one transferStep from the source to NEAR: no Q-network, so the test does not
    depend on the search's tuning); diff-transfer through the nodes is compared in the JSON test."""
    from ros_difftransfer.transfer.run import run_transfer

    t0 = time.monotonic()
    response = ros.call(
        TransferToDelta, f"{PLANNER}/transfer_to_delta", transfer_request(NEAR, "direct"), timeout=300.0
    )
    print(f"TransferToDelta {NEAR}: {time.monotonic() - t0:.1f} s, {response.message}")
    assert response.success and response.status == STATUS_OK, response.message
    assert response.message.startswith("reached target")
    hops = list(response.path.hops)
    assert hops and hops[-1].accepted and from_f64(hops[-1].delta).tolist() == NEAR
    assert response.actions.steps == get_task(TASK).steps and from_f64(response.actions.delta).tolist() == NEAR
    summary = response.summary
    assert summary.distance <= get_task(TASK).success_threshold and summary.distance_unit == "deg"
    assert (summary.task, summary.method, summary.success, summary.reason) == (TASK, "direct", True, "reached target")
    assert Path(response.bag_path).is_dir() and Path(response.bag_path).parent == ros_nodes.base / "bags"
    local = run_transfer(get_task(TASK), NEAR, method="direct", seed=0, config=config(), write_bag=False)
    assert np.array_equal(from_f64(response.actions.actuator_targets).reshape(local.actions.shape), local.actions)
    assert (summary.iterations, summary.subtasks, summary.distance) == (
        local.iterations,
        local.subtasks,
        local.distance,
    )
    assert summary.distance_mjx == local.distance_mjx  # the sim node's rollout, not the planner's
    assert f"(MJX {local.distance_mjx:.3g})" in response.message


def test_action_transfer_gives_feedback_per_hop(ros):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    progress = ros.subscribe(PathHop, f"{PLANNER}/progress", 100)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    paths = ros.subscribe(TransferPath, f"{PLANNER}/path", latched)
    ros.wait_for(lambda: ros.node.count_publishers(f"{PLANNER}/progress") >= 1, 10.0, "progress publisher matched")
    feedback: list = []
    goal = Transfer.Goal(task=TASK, delta_target=f64(LINE), method="linear", seed=0, budget=0)
    handle = send_goal(ros, goal, feedback)
    wrapped = ros.wait(handle.get_result_async(), 300.0)
    result = wrapped.result
    assert result.success and result.status == STATUS_OK, result.message
    from action_msgs.msg import GoalStatus

    assert wrapped.status == GoalStatus.STATUS_SUCCEEDED
    hops = list(result.path.hops)
    # the linear path to LINE has two hops, then maybe the target's refinement (a third to LINE)
    assert len(hops) in (2, 3) and all(h.accepted for h in hops)
    assert from_f64(hops[1].delta).tolist() == LINE and from_f64(hops[-1].delta).tolist() == LINE
    ros.wait_for(lambda: len(feedback) >= len(hops), 5.0, "one feedback per hop")
    assert [f.hop_index for f in feedback] == [h.hop_index for h in hops] == list(range(len(hops)))
    assert [from_f64(f.hop_delta).tolist() for f in feedback] == [from_f64(h.delta).tolist() for h in hops]
    assert [f.iterations_so_far for f in feedback] == list(np.cumsum([h.iterations for h in hops]))
    assert feedback[-1].iterations_so_far == result.summary.iterations
    ros.wait_for(lambda: len(progress) >= len(hops) and len(paths) >= 1, 10.0, "progress and path messages")
    assert [p.hop_index for p in progress[-len(hops) :]] == list(range(len(hops)))
    assert paths[-1].method == "linear" and [h.hop_index for h in paths[-1].hops] == list(range(len(hops)))


def test_via_ros_json_equals_in_process_run(ros_nodes):
    """Same seed, same config: the JSON of `--via-ros` is the in-process run's, hop for hop. The
    hard target: the default's probe samples for contact, then takes gradient steps (8 iterations
    at seed 0), every one of them through the nodes."""
    from ros_difftransfer.nodes.client import transfer_via_ros
    from ros_difftransfer.transfer.run import run_transfer

    hard = list(get_task(TASK).hard_target)
    hops: list = []
    t0 = time.monotonic()
    via = transfer_via_ros(TASK, hard, "diff-transfer", 0, 20, "", timeout=600.0, use_action=True, on_hop=hops.append)
    wall_ros = time.monotonic() - t0
    t0 = time.monotonic()
    local = run_transfer(get_task(TASK), hard, seed=0, config=config(budget=20), write_bag=False).to_json()
    print(
        f"diff-transfer to {hard} with budget 20: run {via['wall_s']:.1f} s in the planner ({wall_ros:.1f} s for "
        f"transfer_via_ros, discovery included), {local['wall_s']:.1f} s in-process; "
        f"{len(local['path'])} attempts, {local['iterations']} iterations"
    )
    assert local["iterations"] > 1 and local["cost"]["gradient_evals"] >= 1
    assert [h.hop_index for h in hops] == [h["hop"] for h in via["path"]]
    assert via.keys() == local.keys()
    for key in via:
        if key not in ("wall_s", "bag", "cost"):
            assert same(via[key], local[key]), key
    untimed = [{k: v for k, v in r["cost"].items() if k != "sim_s"} for r in (via, local)]
    assert untimed[0] == untimed[1]  # the same simulation, counted the same way through the nodes
    assert via["bag"] and Path(via["bag"]).is_dir()
    # Every field is the run's own, as its bag records it: the client rebuilt nothing.
    from ros_difftransfer.bags import read_hops, read_summary
    from ros_difftransfer.search.result import run_json

    assert same(via, run_json(read_summary(via["bag"]), read_hops(via["bag"]), via["bag"]))
    assert np.isfinite(via["distance_mjx"]) and via["rollouts"] == local["rollouts"] > via["iterations"]


def test_cancel_stops_the_job_within_bound_and_busy_is_refused(ros):
    from action_msgs.msg import GoalStatus

    feedback: list = []
    goal = Transfer.Goal(task=TASK, delta_target=f64(FAR), method="diff-transfer-paper", seed=1, budget=1000)
    handle = send_goal(ros, goal, feedback)
    ros.wait_for(lambda: len(feedback) >= 1, 300.0, "the first hop's feedback")

    t0 = time.monotonic()
    busy = ros.call(TransferToDelta, f"{PLANNER}/transfer_to_delta", transfer_request(NEAR), timeout=BUSY_BOUND_S)
    assert time.monotonic() - t0 < BUSY_BOUND_S
    assert not busy.success and busy.status == STATUS_BUSY and "busy" in busy.message, busy.message
    second = send_goal(ros, Transfer.Goal(task=TASK, delta_target=f64(NEAR), method="diff-transfer"))
    refused = ros.wait(second.get_result_async(), BUSY_BOUND_S)
    assert refused.status == GoalStatus.STATUS_ABORTED and refused.result.status == STATUS_BUSY

    t0 = time.monotonic()
    cancel = ros.wait(handle.cancel_goal_async(), 10.0)
    assert len(cancel.goals_canceling) == 1
    wrapped = ros.wait(handle.get_result_async(), 60.0)
    elapsed = time.monotonic() - t0
    print(f"cancel -> result in {elapsed:.2f} s after {len(feedback)} hops")
    assert wrapped.status == GoalStatus.STATUS_CANCELED, f"the job ended before the cancel: {wrapped.result.message}"
    assert wrapped.result.status == STATUS_CANCELED and not wrapped.result.success
    # "stopped ..." when the cancel cut the search short; the late-cancel prefix when the cut-short
    # run reached the target anyway (still CANCELED: the cancel was accepted).
    assert wrapped.result.message.startswith(("stopped", "canceled (the cancel was accepted")), wrapped.result.message
    assert elapsed < CANCEL_BOUND_S
    # The hop running when the goal was canceled was stopped too: the next request runs at once.
    response = ros.call(
        TransferToDelta, f"{PLANNER}/transfer_to_delta", transfer_request(NEAR, "direct"), timeout=300.0
    )
    assert response.success and response.status == STATUS_OK, response.message


BAD_TRANSFERS = [
    (dict(task="open_fridge"), "unknown task 'open_fridge'"),
    (dict(task=""), "no task given"),
    (dict(delta=[0.01, 0.0, 0.0]), "must have 6 values"),
    (dict(delta=[0.01, float("nan"), 0.0, 0.0, 0.0, 0.0]), "must be finite"),
    (dict(delta=[0.5, 0.0, 0.0, 0.0, 0.0, 0.0]), "outside the bounds"),
    (dict(method="teleport"), "unknown method 'teleport'"),
    (dict(source_bag="/no/such/bag"), "does not exist"),
]


def test_bad_requests_are_refused_and_the_next_good_one_succeeds(ros):
    for fields, fragment in BAD_TRANSFERS:
        response = ros.call(TransferToDelta, f"{PLANNER}/transfer_to_delta", transfer_request(**fields), timeout=10.0)
        assert not response.success and response.status == STATUS_INVALID, (fields, response.message)
        assert fragment in response.message, (fields, response.message)
    src = source()
    T, m = src.actuator_targets.shape
    bad_rollouts = []
    for change, fragment in (
        ({"actuator_targets": f64([]), "steps": 0}, "empty"),
        ({"actuator_targets": f64(src.actuator_targets[:-1])}, "needs T x m"),
        ({"actuator_targets": f64(np.full((T, m), np.nan))}, "must be finite"),
        ({"task": "open_fridge"}, "unknown task"),
        ({"delta": f64([0.0] * 5)}, "6 values"),
        ({"joint_names": list(reversed(ROBOT_JOINTS))}, "joint_names"),
    ):
        msg = record_to_msg(src)
        for k, v in change.items():
            setattr(msg, k, v)
        bad_rollouts.append((msg, fragment))
    for msg, fragment in bad_rollouts:
        response = ros.call(Rollout, f"{SIM}/rollout", Rollout.Request(actions=msg), timeout=10.0)
        assert not response.success and response.status == STATUS_INVALID and fragment in response.message, (
            response.message
        )
        response = ros.call(
            TransferStep,
            f"{TRANSFER}/transfer_step",
            TransferStep.Request(initial=msg, delta_next=f64(NEAR)),
            timeout=10.0,
        )
        assert not response.success and response.status == STATUS_INVALID and fragment in response.message, (
            response.message
        )
    for change, fragment in (
        ({"batch": 0}, "batch must be >= 1"),
        ({"steps": T - 1}, "steps"),
        ({"actuator_targets": f64(src.actuator_targets[:3])}, "B x T x m"),
        ({"deltas": f64([0.0] * 7)}, "expected 1 x 6"),
        ({"deltas": f64([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])}, "outside the bounds"),
    ):
        request = RolloutGrad.Request(
            task=TASK, batch=1, steps=T, actuator_targets=f64(src.actuator_targets), deltas=f64(np.zeros(6))
        )
        for k, v in change.items():
            setattr(request, k, v)
        response = ros.call(RolloutGrad, f"{SIM}/rollout_grad", request, timeout=10.0)
        assert not response.success and response.status == STATUS_INVALID and fragment in response.message, (
            response.message
        )
    response = ros.call(
        TransferStep,
        f"{TRANSFER}/transfer_step",
        TransferStep.Request(initial=record_to_msg(src), delta_next=f64([1.0] * 6)),
        timeout=10.0,
    )
    assert response.status == STATUS_INVALID and "outside the bounds" in response.message
    handle = send_goal(ros, Transfer.Goal(task="open_fridge", delta_target=f64(NEAR)))
    refused = ros.wait(handle.get_result_async(), 10.0)
    assert refused.result.status == STATUS_INVALID and "unknown task" in refused.result.message
    # and the nodes still serve:
    response = ros.call(
        TransferToDelta, f"{PLANNER}/transfer_to_delta", transfer_request(NEAR, "direct"), timeout=300.0
    )
    assert response.success and response.status == STATUS_OK, response.message


# --------------------------------------------------------------------------- missing peers, up()


def _node_process(key: str, node_name: str, params: list[str], log: Path) -> subprocess.Popen:
    """One node by `difftransfer run NODE` (its exit through entry.end_process), renamed, with -p parameters."""
    args = ["--ros-args", "-r", f"__node:={node_name}"] + [a for p in params for a in ("-p", p)]
    return subprocess.Popen(
        [sys.executable, "-m", "ros_difftransfer.cli", "run", key, *args],
        stdout=log.open("wb"),
        stderr=subprocess.STDOUT,
    )


def test_missing_peer_gives_a_clear_timeout_message(ros, tmp_path):
    from ros_difftransfer.nodes.client import transfer_via_ros
    from ros_difftransfer.nodes.peers import PeerTimeout

    t0 = time.monotonic()
    with pytest.raises(PeerTimeout, match=r"no planner: service /no_planner/transfer_to_delta is not available"):
        transfer_via_ros(TASK, NEAR, planner="/no_planner", peer_wait=1.0)
    assert time.monotonic() - t0 < 10.0

    planner_params = [f"{k}:={v}" for k, v in TEST_PLANNER.items()] + [
        "transfer_node:=/no_transfer",
        "peer_wait_s:=1.0",
        "write_bag:=false",
    ]
    procs = [
        _node_process(
            "transfer", "lonely_transfer", ["sim_node:=/no_sim", "peer_wait_s:=1.0"], tmp_path / "transfer.log"
        ),
        _node_process("planner", "lonely_planner", planner_params, tmp_path / "planner.log"),
    ]
    try:
        src = source()
        ros.client(TransferStep, "/lonely_transfer/transfer_step")  # waits for the process to be up
        ros.client(TransferToDelta, "/lonely_planner/transfer_to_delta")
        t0 = time.monotonic()
        response = ros.call(
            TransferStep,
            "/lonely_transfer/transfer_step",
            TransferStep.Request(initial=record_to_msg(src), delta_next=f64(NEAR)),
            timeout=60.0,
        )
        print(f"missing sim node: answered in {time.monotonic() - t0:.1f} s: {response.message}")
        assert time.monotonic() - t0 < 10.0
        assert not response.success and response.status == STATUS_FAILED
        assert "no sim node of the pool (/no_sim) offers rollout_grad after 1 s: are they running" in response.message
        t0 = time.monotonic()
        response = ros.call(TransferToDelta, "/lonely_planner/transfer_to_delta", transfer_request(NEAR), timeout=120.0)
        print(f"missing transfer node: answered in {time.monotonic() - t0:.1f} s: {response.message}")
        assert time.monotonic() - t0 < 30.0  # loading the source and pretraining the Q-network come first
        assert not response.success and response.status == STATUS_FAILED
        assert (
            "service /no_transfer/transfer_step is not available after 1 s: is the transfer node running"
            in response.message
        )
    finally:
        for p in procs:
            p.send_signal(2)
        codes = [p.wait(timeout=30) for p in procs]
    assert codes == [0, 0], [(tmp_path / f).read_text()[-2000:] for f in ("transfer.log", "planner.log")]


def test_up_waits_until_ready_and_stops_all_on_sigterm(tmp_path):
    """`difftransfer up` in its own DDS domain: ready message, then SIGTERM stops every node cleanly."""
    import signal

    code = "import sys; from ros_difftransfer.nodes.supervisor import up; sys.exit(up())"  # config/params.yaml
    env = {**os.environ, "ROS_DOMAIN_ID": str(OTHER_DOMAIN_ID)}
    t0 = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, env=env, text=True
    )
    lines = []
    try:
        for line in proc.stderr:
            lines.append(line)
            if "ready in" in line or "stopped" in line:
                break
        assert "ready in" in lines[-1], "".join(lines)
        print(f"difftransfer up: {lines[-1].strip()} (process start to ready: {time.monotonic() - t0:.1f} s)")
        proc.send_signal(signal.SIGTERM)
        _, rest = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, "".join(lines) + rest
    assert "difftransfer up: stopped difftransfer_sim (0), difftransfer_transfer (0), difftransfer_planner (0)" in rest


def test_planner_parameters_are_checked_as_one_config(ros):
    """Every PathSearchConfig field is a planner parameter; a change that makes no valid config is refused."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, SetParameters

    def set_budget(value: int):
        p = Parameter(name="budget", value=ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value))
        return ros.call(SetParameters, f"{PLANNER}/set_parameters", SetParameters.Request(parameters=[p])).results[0]

    from ros_difftransfer.nodes.planner_jobs import config_defaults

    names = list(config_defaults())
    values = ros.call(GetParameters, f"{PLANNER}/get_parameters", GetParameters.Request(names=names)).values
    assert len(values) == len(names) and all(v.type != ParameterType.PARAMETER_NOT_SET for v in values)
    refused = set_budget(0)
    assert not refused.successful and "budget must be >= 1" in refused.reason
    assert set_budget(TEST_PLANNER["budget"] + 1).successful
    assert set_budget(TEST_PLANNER["budget"]).successful


def test_a_kitchen_task_transfers_through_the_nodes_with_both_judges(ros_nodes):
    """The Franka's nine actuators and the benchmark's verdict go through the messages: DMP (no
    gradient; the planner's final MJX replay is the sim node's) to a small Δs, via the nodes and
    in-process, the same JSON."""
    from ros_difftransfer.nodes.client import transfer_via_ros
    from ros_difftransfer.transfer.run import run_transfer

    task = get_task("kitchen_light_switch")
    delta = [0.005, -0.005, 0.0, 0.0, 0.0, 0.02]
    via = transfer_via_ros(task.name, delta, "dmp", 0, 0, "", timeout=600.0, use_action=False)
    local = run_transfer(task, delta, method="dmp", seed=0, write_bag=False).to_json()
    assert via["benchmark"] == "light switch" and isinstance(via["benchmark_success"], bool)
    for key in ("success", "distance", "distance_mjx", "benchmark_success", "benchmark_distance", "iterations"):
        assert same(via[key], local[key]), key
    from ros_difftransfer.bags import read_actions

    actions = read_actions(via["bag"])
    assert actions.joint_names == task.joint_names and actions.actuator_targets.shape == (task.steps, 9)
