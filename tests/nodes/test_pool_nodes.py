"""A pool of two sim nodes (`difftransfer up --sims 2`) over real DDS, in a domain of its own.

The transfer node splits its batched calls over both sim nodes; a transfer through the planner
(the TransferMany action: per-target feedback) equals the in-process runs; a sim node killed
with SIGKILL in the middle of a batched call costs that call a retry of its share, and the
answer is the one the pool gives without the kill.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from ros_support import FAR, LINE, NEAR, SKIP_REASON, TASK, TEST_PLANNER, own_client, own_nodes

pytestmark = pytest.mark.ros
if SKIP_REASON:
    pytest.skip(SKIP_REASON, allow_module_level=True)

from difftransfer_interfaces.action import TransferMany  # noqa: E402
from difftransfer_interfaces.msg import HopRequest  # noqa: E402
from difftransfer_interfaces.srv import TransferSteps  # noqa: E402

from ros_difftransfer.nodes.messages import STATUS_OK, f64, from_f64, record_to_msg  # noqa: E402
from ros_difftransfer.tasks import get_task  # noqa: E402

SIMS = ["/difftransfer_sim", "/difftransfer_sim_1"]
TRANSFER, PLANNER = "/difftransfer_transfer", "/difftransfer_planner"
#: Iterations of each hop of the batched call that the kill lands in (ε_t too small to stop early).
ITERATIONS = 12


@pytest.fixture(scope="module")
def pool(tmp_path_factory):
    with own_nodes(tmp_path_factory.mktemp("pool"), TASK, planner={"transfer_timeout_s": 300.0}, sims=2) as group:
        yield group


@pytest.fixture(scope="module")
def ros(pool):
    with own_client() as client:
        yield client


def _source():
    from ros_difftransfer.engine.demos import load_source
    from ros_difftransfer.tasks import get_task

    return load_source(get_task(TASK))


def _steps_request() -> TransferSteps.Request:
    src = record_to_msg(_source())
    hops = [
        HopRequest(initial=src, delta_next=f64(d), n_epoch=ITERATIONS, learning_rate=0.005, eps_t=1e-12)
        for d in (NEAR, LINE)
    ]
    return TransferSteps.Request(hops=hops, batch_width=2)


def _cpu_s(pid: int) -> float:
    """CPU seconds (user + system) process ``pid`` has used: its progress through a call, which
    a loaded machine stretches in wall time but not in CPU time."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@pytest.fixture(scope="module")
def reference(pool, ros):
    """The batched call of two hops through the pool, nothing killed, and the CPU seconds the
    second sim node spent on it when warm (the first call also loads the batched shapes)."""
    ros.call(TransferSteps, f"{TRANSFER}/transfer_steps", _steps_request(), timeout=900.0)
    pid = pool.procs["sim_1"].pid
    cpu0 = _cpu_s(pid)
    response = ros.call(TransferSteps, f"{TRANSFER}/transfer_steps", _steps_request(), timeout=900.0)
    return response, _cpu_s(pid) - cpu0


def _actions(result) -> np.ndarray:
    return from_f64(result.actions.actuator_targets)


def test_the_pool_started_and_both_sim_nodes_share_a_batched_call(pool, reference) -> None:
    from ros_difftransfer.sim.simulator import get_simulator
    from ros_difftransfer.sim.transfer_step import transfer_step

    reference, _ = reference
    assert [pool.specs[k].name for k in pool.procs][:2] == ["difftransfer_sim", "difftransfer_sim_1"]
    assert reference.success and reference.status == STATUS_OK, reference.message
    assert reference.sim_nodes == SIMS and min(reference.sim_calls) >= ITERATIONS, (
        reference.sim_nodes,
        reference.sim_calls,
    )
    # (a retry here would be a sim node descheduled for seconds on a loaded machine: legitimate, and harmless)
    print(f"two hops through the pool: {reference.message}; {reference.sim_retries} retries")
    # one RolloutGrad per iteration for both hops (split over the pool), one rollout batch for the judges
    assert reference.batched_calls == ITERATIONS + 1
    src = _source().actuator_targets
    for result, delta in zip(reference.results, (NEAR, LINE), strict=True):
        alone = transfer_step(
            get_simulator(get_task(TASK)), src, np.array(delta), n_epoch=ITERATIONS, learning_rate=0.005, eps_t=1e-12
        )
        assert (result.iterations, result.reason) == (alone.iterations, alone.reason) == (ITERATIONS, "n_epoch reached")
        # each share of one row runs the sim node's unbatched gradient: the in-process bits
        np.testing.assert_array_equal(_actions(result), alone.actions.reshape(-1))


def test_transfer_many_through_the_pool_equals_the_runs_in_process(ros) -> None:
    from rclpy.action import ActionClient

    from ros_difftransfer.search.config import PathSearchConfig
    from ros_difftransfer.transfer.run import run_transfer

    client = ActionClient(ros.node, TransferMany, f"{PLANNER}/transfer_many")
    assert client.wait_for_server(timeout_sec=30.0)
    feedback: list = []
    goal = TransferMany.Goal(task=TASK, targets=f64([*NEAR, *FAR]), method="diff-transfer-paper", seed=0)
    handle = ros.wait(client.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m.feedback)), 60.0)
    assert handle.accepted
    result = ros.wait(handle.get_result_async(), 900.0).result
    assert result.status == STATUS_OK and result.success and result.reached == 2, result.message
    config = PathSearchConfig(**TEST_PLANNER)
    for i, delta in enumerate((NEAR, FAR)):
        local = run_transfer(
            get_task(TASK), delta, method="diff-transfer-paper", seed=0, config=config, write_bag=False
        )
        summary, path = result.summaries[i], result.paths[i]
        assert (summary.success, summary.iterations, summary.subtasks) == (
            local.success,
            local.iterations,
            local.subtasks,
        )
        assert [h.iterations for h in path.hops] == [h.iterations for h in local.hops]
        assert summary.distance == pytest.approx(local.distance, abs=1e-6)
        assert result.bag_paths[i] and not result.errors[i]
        mine = [f for f in feedback if f.target_index == i]
        assert [f.hop.hop_index for f in mine if not f.target_done] == list(range(len(local.hops)))
        assert [f.summary.iterations for f in mine if f.target_done] == [local.iterations]
    assert max(f.targets_done for f in feedback) == 2


def test_transfer_many_is_canceled_as_a_whole(ros) -> None:
    from action_msgs.msg import GoalStatus
    from rclpy.action import ActionClient

    from ros_difftransfer.nodes.messages import STATUS_CANCELED

    client = ActionClient(ros.node, TransferMany, f"{PLANNER}/transfer_many")
    assert client.wait_for_server(timeout_sec=30.0)
    feedback: list = []
    goal = TransferMany.Goal(task=TASK, targets=f64([*FAR, *FAR]), method="diff-transfer-paper", seed=1, budget=1000)
    handle = ros.wait(client.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m.feedback)), 60.0)
    ros.wait_for(lambda: len(feedback) >= 1, 300.0, "the first hop's feedback")
    t0 = time.monotonic()
    assert len(ros.wait(handle.cancel_goal_async(), 10.0).goals_canceling) == 1
    wrapped = ros.wait(handle.get_result_async(), 120.0)
    print(f"TransferMany cancel -> result in {time.monotonic() - t0:.1f} s")
    assert wrapped.status == GoalStatus.STATUS_CANCELED, wrapped.result.message
    assert wrapped.result.status == STATUS_CANCELED and wrapped.result.reached == 0
    assert [s.reason for s in wrapped.result.summaries] == ["stopped", "stopped"]


def test_a_sim_node_killed_during_a_batched_call_costs_a_retry_not_the_transfer(pool, ros, reference) -> None:
    """Must run last in this module: the pool is one sim node short afterwards."""
    reference, cpu = reference
    answer: dict = {}

    def call() -> None:
        answer["response"] = ros.call(TransferSteps, f"{TRANSFER}/transfer_steps", _steps_request(), timeout=900.0)

    victim = pool.procs["sim_1"]
    cpu0 = _cpu_s(victim.pid)
    worker = threading.Thread(target=call)
    worker.start()
    # Kill once the node has done 40% of the CPU work the same call cost it unkilled: inside the
    # call on any machine (load stretches a call's wall, not its CPU seconds).
    while worker.is_alive() and _cpu_s(victim.pid) - cpu0 < 0.4 * cpu:
        time.sleep(0.01)
    assert worker.is_alive(), "the batched call ended before the sim node had done 40% of its work"
    victim.send_signal(signal.SIGKILL)
    worker.join(timeout=900.0)
    response = answer["response"]
    assert pool.procs["sim_1"].wait(timeout=10) == -signal.SIGKILL
    assert response.success and response.status == STATUS_OK, response.message
    assert response.sim_retries >= 1
    # the killed node answered its chunks of the calls before the kill, none after
    calls = dict(zip(response.sim_nodes, response.sim_calls, strict=True))
    assert 0 < calls.get(SIMS[1], 0) < ITERATIONS <= calls[SIMS[0]], calls
    for got, want in zip(response.results, reference.results, strict=True):
        assert (got.iterations, got.reason, got.success) == (want.iterations, want.reason, want.success)
        np.testing.assert_array_equal(_actions(got), _actions(want))
