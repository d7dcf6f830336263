"""The planner's goal protocol, deterministically: a goal whose cancel was accepted ends CANCELED.

The issue's case: the cancel arrives while the last hop runs, and that cut-short hop reaches the
target anyway, so the run succeeds; the goal used to end SUCCEEDED. Here the planner node runs
in this process (its own name, so it does not meet the session's planner) with a hop function
that waits until the goal's cancel has been accepted and then reports the target reached; the
run goes on through the library (direct, the target's refinement, the C-engine replay, no bag).
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
import pytest
from ros_support import SKIP_REASON, TASK, TEST_PLANNER, RosClient

pytestmark = pytest.mark.ros
if SKIP_REASON:
    pytest.skip(SKIP_REASON, allow_module_level=True)

from ros_difftransfer.nodes.planner_node import Job, PlannerNode  # noqa: E402
from ros_difftransfer.nodes.ros_port import HopResult  # noqa: E402
from ros_difftransfer.search.result import Cost  # noqa: E402

NAME = "cancel_test_planner"


class _StallingPort:
    """A solver port whose hops wait for the goal's stop, then report success (nothing is optimised)."""

    def __init__(self, job: Job, started: threading.Event) -> None:
        self.job, self.started, self.cost = job, started, Cost()
        self.task, self.T, self.m = job.task, job.task.steps, 7

    def transfer_step(self, step) -> HopResult:
        actions, delta_start, delta_next, max_iterations, eps_t, sampling = vars(step).values()
        self.started.set()
        assert self.job.stop.wait(60.0), "the cancel never reached the job"
        return HopResult(
            loss=0.0,
            success=True,
            actions=np.asarray(actions, float),
            iterations=1,
            distance=0.0,
            nonfinite_gradients=0,
            rollouts=2,
            gradient_evals=1,
            batched_calls=2,
            reason="reached the sub-task",
        )

    def rollout_batch(self, actions, deltas):
        return np.zeros(len(actions)), np.zeros(len(actions))


class _StallingPlanner(PlannerNode):
    """A planner whose port stalls each hop until the goal's stop."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.hop_started = threading.Event()

    def _port(self, job: Job) -> _StallingPort:
        return _StallingPort(job, self.hop_started)


@pytest.fixture()
def planner():
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.parameter import Parameter

    context = Context()
    rclpy.init(context=context)
    overrides = [Parameter(k, value=v) for k, v in TEST_PLANNER.items()] + [
        Parameter("write_bag", value=False),
        Parameter("peer_wait_s", value=0.2),
        Parameter("transfer_node", value="/no_transfer"),
        Parameter("sim_node", value="/no_sim"),
    ]
    node = _StallingPlanner(
        context=context, cli_args=["--ros-args", "-r", f"__node:={NAME}"], parameter_overrides=overrides
    )
    executor = MultiThreadedExecutor(num_threads=4, context=context)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    yield node
    node.close()
    executor.shutdown(timeout_sec=2.0)
    node.destroy_node()
    context.try_shutdown()


def test_a_goal_whose_cancel_was_accepted_ends_canceled_even_if_the_run_succeeded(planner) -> None:
    from action_msgs.msg import GoalStatus
    from difftransfer_interfaces.action import Transfer
    from rclpy.action import ActionClient

    from ros_difftransfer.nodes.messages import STATUS_CANCELED, f64

    ros = RosClient()
    try:
        client = ActionClient(ros.node, Transfer, f"/{NAME}/transfer")
        assert client.wait_for_server(timeout_sec=30.0)
        goal = Transfer.Goal(task=TASK, delta_target=f64(np.zeros(6)), method="direct")
        handle = ros.wait(client.send_goal_async(goal), 30.0)
        assert handle.accepted
        assert planner.hop_started.wait(60.0)
        cancel = ros.wait(handle.cancel_goal_async(), 30.0)
        assert len(cancel.goals_canceling) == 1  # accepted
        wrapped = ros.wait(handle.get_result_async(), 120.0)
    finally:
        ros.close()
    result = wrapped.result
    assert result.summary.success, "the run itself reached the target (the case of the issue)"
    assert wrapped.status == GoalStatus.STATUS_CANCELED, result.message
    assert result.status == STATUS_CANCELED and not result.success
    assert result.message.startswith("canceled"), result.message
