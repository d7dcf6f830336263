"""A shape transfer through the nodes over real DDS (issue #40): the Transfer action with shape
fields, its JointTrajectory published, the bag verified on the target shape; a malformed or
out-of-bounds shape is refused naming the field, and the planner goes on serving.

The nodes run as separate processes in a DDS domain of their own (OTHER_DOMAIN_ID), the sim node
warm for the shape task.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from ros_support import SKIP_REASON, RosClient, own_client, own_nodes

pytestmark = pytest.mark.ros
if SKIP_REASON:
    pytest.skip(SKIP_REASON, allow_module_level=True)

from action_msgs.msg import GoalStatus  # noqa: E402
from difftransfer_interfaces.action import Transfer, TransferMany  # noqa: E402
from difftransfer_interfaces.srv import TransferToDelta  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from ros_difftransfer.engine.replay import replay  # noqa: E402
from ros_difftransfer.nodes.messages import STATUS_INVALID, STATUS_OK, f64, from_f64  # noqa: E402
from ros_difftransfer.nodes.spec import PLANNER  # noqa: E402
from ros_difftransfer.tasks import get_task  # noqa: E402

TASK = "open_drawer_handle"
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The handle bar 5 cm farther out: the demonstration pulls it short, one gradient step reaches it.
STANDOFF = 0.05


@pytest.fixture(scope="module")
def shape_nodes(tmp_path_factory):
    with own_nodes(tmp_path_factory.mktemp("shape_nodes"), TASK, planner={"budget": 300, "n_epoch": 300}) as group:
        yield group


@pytest.fixture(scope="module")
def ros(shape_nodes):
    with own_client() as client:
        yield client


def _goal(ros: RosClient, **fields) -> Transfer.Result:
    client = ActionClient(ros.node, Transfer, f"/{PLANNER.name}/transfer")
    assert client.wait_for_server(timeout_sec=60.0)
    handle = ros.wait(client.send_goal_async(Transfer.Goal(task=TASK, seed=0, **fields)), 60.0)
    assert handle.accepted
    wrapped = ros.wait(handle.get_result_async(), 900.0)
    return wrapped.status, wrapped.result


@pytest.mark.parametrize(
    "names, values, field",
    [
        (["standoff", "standoff"], [0.01, 0.02], "shape_names[1]: standoff is given twice"),
        (["handle_colour"], [0.01], "shape_names[0]: task open_drawer_handle has no shape parameter 'handle_colour'"),
        (["standoff"], [], "shape_values: 0 values for the 1 names of shape_names"),
        (["standoff"], [9.0], "shape_values[0]: standoff=9 not in"),
        (["standoff"], [float("nan")], "shape_values[0]: standoff=nan not in"),
    ],
)
def test_a_bad_shape_is_refused_naming_the_field(ros, names, values, field) -> None:
    status, result = _goal(ros, method="direct", shape_names=names, shape_values=f64(values))
    assert status == GoalStatus.STATUS_ABORTED and result.status == STATUS_INVALID and not result.success
    assert result.message.startswith(f"transfer refused: {field}"), result.message
    response = ros.call(
        TransferToDelta,
        f"/{PLANNER.name}/transfer_to_delta",
        TransferToDelta.Request(task=TASK, method="direct", shape_names=names, shape_values=f64(values)),
    )
    assert response.status == STATUS_INVALID and field in response.message, response.message


def test_transfer_many_refuses_a_short_shapes_field(ros) -> None:
    client = ActionClient(ros.node, TransferMany, f"/{PLANNER.name}/transfer_many")
    assert client.wait_for_server(timeout_sec=60.0)
    goal = TransferMany.Goal(task=TASK, targets=f64([0.0] * 12), shape_names=["standoff"], shapes=f64([0.01]))
    handle = ros.wait(client.send_goal_async(goal), 60.0)
    result = ros.wait(handle.get_result_async(), 120.0).result
    assert result.status == STATUS_INVALID and "shapes: expected 2 targets x 1 shape_names = 2 values" in result.message


def test_a_shape_transfer_by_the_action_publishes_its_trajectory(ros, tmp_path, capsys) -> None:
    """After the refusals above, the planner still serves: a shape-only target (Δs = 0) by the
    action, judged on the target shape, its JointTrajectory on ~/joint_trajectory."""
    task = get_task(TASK)
    point = np.zeros(task.dim)
    point[6] = STANDOFF
    assert not replay(task, _source_actions(task), point).success  # the demonstration misses it
    received = ros.subscribe(JointTrajectory, f"/{PLANNER.name}/joint_trajectory", LATCHED)
    status, result = _goal(ros, method="direct", shape_names=["standoff"], shape_values=f64([STANDOFF]))
    assert status == GoalStatus.STATUS_SUCCEEDED and result.status == STATUS_OK and result.success, result.message
    np.testing.assert_allclose(from_f64(result.summary.delta_target), point, rtol=0, atol=1e-12)
    ros.wait_for(lambda: received, 30.0, "a JointTrajectory on ~/joint_trajectory")
    got = np.array([list(p.positions) for p in received[-1].points])
    assert got.shape == (task.steps, len(task.joint_names))
    assert replay(task, got, point).success  # the published motion opens the target shape's drawer
    assert replay(task, got, np.zeros(task.dim)).object_joint[-1] != replay(task, got, point).object_joint[-1]

    from ros_difftransfer.cli import main

    assert main(["verify", result.bag_path, "--json"]) == 0  # replayed on the bag's target shape
    out = json.loads(capsys.readouterr().out)
    assert out["success"] and out["shape"]["standoff"] == pytest.approx(STANDOFF)


def _source_actions(task) -> np.ndarray:
    from ros_difftransfer.engine.demos import load_source

    return load_source(task).actuator_targets
