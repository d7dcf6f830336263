"""A robot's interfaces over real DDS: targets as PoseStamped, results as JointTrajectory.

The session's nodes (conftest.py) serve close_grill. A test-side rclpy node subscribes to the
planner's ``~/joint_trajectory`` as a controller would; the trajectory it receives is replayed in
the C engine, compared with the result bag's copy, and sent again from the bag under a
controller's topic name by ``bag play --remap``.
"""

from __future__ import annotations

import numpy as np
import pytest
from ros_support import NEAR, SKIP_REASON, TASK

pytestmark = pytest.mark.ros
if SKIP_REASON:
    pytest.skip(SKIP_REASON, allow_module_level=True)

from difftransfer_interfaces.action import TransferMany  # noqa: E402
from difftransfer_interfaces.srv import TransferToDelta  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from ros_difftransfer.bags import TOPIC_JOINT_TRAJECTORY, TrajectoryRecord, read_actions, read_joint_trajectory  # noqa: E402
from ros_difftransfer.engine.replay import replay  # noqa: E402
from ros_difftransfer.engine.scene import scene_facts  # noqa: E402
from ros_difftransfer.nodes.client import pose_stamped  # noqa: E402
from ros_difftransfer.nodes.messages import STATUS_INVALID, STATUS_OK, f64, from_f64  # noqa: E402
from ros_difftransfer.nodes.spec import PLANNER  # noqa: E402
from ros_difftransfer.tasks import get_task  # noqa: E402
from ros_difftransfer.tasks.pose import task_pose_of_delta  # noqa: E402

SERVICE = f"/{PLANNER.name}/transfer_to_delta"
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _record(msg: JointTrajectory) -> TrajectoryRecord:
    return TrajectoryRecord(
        list(msg.joint_names),
        [list(p.positions) for p in msg.points],
        [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points],
        [list(p.velocities) for p in msg.points],
        [list(p.accelerations) for p in msg.points],
    )


def _check_one_smooth_motion(
    got: TrajectoryRecord, limits: dict[str, float], vmax: np.ndarray, amax: np.ndarray
) -> None:
    """What a controller's spline makes of the points, worked out here on its own: the cubic through
    each two points' positions and velocities has, at every inner point, the acceleration that point
    carries from both sides (one C2 motion, which a quintic through them runs as it is), and the
    points' speeds and accelerations are no higher than the result's `limits` say."""
    h = np.diff(np.concatenate([[0.0], got.times]))[1:, None]
    p0, p1, v0, v1 = got.positions[:-1], got.positions[1:], got.velocities[:-1], got.velocities[1:]
    start = (6 * (p1 - p0) / h - 4 * v0 - 2 * v1) / h
    end = (-6 * (p1 - p0) / h + 2 * v0 + 4 * v1) / h
    np.testing.assert_allclose(start, got.accelerations[:-1], atol=1e-6 * max(1.0, np.abs(start).max()))
    np.testing.assert_allclose(end, got.accelerations[1:], atol=1e-6 * max(1.0, np.abs(end).max()))
    assert (np.abs(got.velocities).max(axis=0) / vmax).max() <= limits["velocity"] + 1e-9
    assert (np.abs(got.accelerations).max(axis=0) / amax).max() <= limits["acceleration"] + 1e-9


def _request(**fields) -> TransferToDelta.Request:
    return TransferToDelta.Request(task=TASK, method="direct", seed=0, **fields)


def test_a_pose_target_equals_its_delta_and_the_trajectory_reaches_it(ros_nodes, ros) -> None:
    task = get_task(TASK)
    received = ros.subscribe(JointTrajectory, f"/{PLANNER.name}/joint_trajectory", LATCHED)
    by_delta = ros.call(TransferToDelta, SERVICE, _request(delta_target=f64(NEAR)), timeout=600.0)
    assert by_delta.status == STATUS_OK, by_delta.message
    position, orientation = task_pose_of_delta(task, scene_facts(task).base_pose0, NEAR)
    by_pose = ros.call(
        TransferToDelta, SERVICE, _request(target_pose=pose_stamped("world", position, orientation)), timeout=600.0
    )
    assert by_pose.status == STATUS_OK, by_pose.message
    np.testing.assert_allclose(from_f64(by_pose.summary.delta_target), NEAR, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        from_f64(by_pose.actions.actuator_targets), from_f64(by_delta.actions.actuator_targets), rtol=0, atol=1e-9
    )
    assert by_pose.summary.iterations == by_delta.summary.iterations

    ros.wait_for(lambda: len(received) >= 2, 30.0, "two JointTrajectory messages on ~/joint_trajectory")
    got = _record(received[-1])
    assert got.joint_names == task.joint_names
    assert got.positions.shape == (task.steps, len(task.joint_names))
    assert got == read_joint_trajectory(by_pose.bag_path)
    assert np.array_equal(got.positions, read_actions(by_pose.bag_path).actuator_targets)
    _, _, vmax, amax, _ = task.robot.limits.arrays()
    limits = dict(zip(by_pose.summary.limit_names, by_pose.summary.limit_ratios, strict=True))
    _check_one_smooth_motion(got, limits, vmax, amax)
    rep = replay(task, got.positions, np.asarray(NEAR))
    assert rep.success, f"the received trajectory misses the target: d = {rep.distance:.3g}"

    from ros_difftransfer.cli import main

    controller = "/test_controller/joint_trajectory"
    played = ros.subscribe(JointTrajectory, controller, LATCHED)
    code = main(
        [
            "bag",
            "play",
            by_pose.bag_path,
            "--topics",
            TOPIC_JOINT_TRAJECTORY,
            "--remap",
            f"{TOPIC_JOINT_TRAJECTORY}:={controller}",
            "--wait-subscribers",
            "1",
            "--timeout",
            "30",
        ]
    )
    assert code == 0
    ros.wait_for(lambda: played, 10.0, f"the bag's JointTrajectory on {controller}")
    assert _record(played[-1]) == got


@pytest.mark.parametrize(
    "pose, delta, field",
    [
        (("map", [0.55, 0.0, 0.15], [0, 0, 0, 1]), [], "target_pose.header.frame_id"),
        (("world", [0.55, 0.0, 0.15], [0, 0, 0, 2]), [], "target_pose.pose.orientation"),
        (("world", [1.55, 0.0, 0.15], [0, 0, 0, 1]), [], "target_pose.pose.position"),
        (("world", [0.55, 0.0, 0.15], [0, 0, 0, 1]), NEAR, "delta_target and target_pose"),
    ],
)
def test_a_bad_pose_is_refused_naming_the_field(ros_nodes, ros, pose, delta, field) -> None:
    response = ros.call(TransferToDelta, SERVICE, _request(delta_target=f64(delta), target_pose=pose_stamped(*pose)))
    assert response.status == STATUS_INVALID and response.message.startswith(f"transfer refused: {field}"), (
        response.message
    )


def test_transfer_many_refuses_a_pose_in_another_frame(ros_nodes, ros) -> None:
    from rclpy.action import ActionClient

    client = ActionClient(ros.node, TransferMany, f"/{PLANNER.name}/transfer_many")
    assert client.wait_for_server(timeout_sec=30.0)
    goal = TransferMany.Goal(
        task=TASK,
        target_poses=[
            pose_stamped("world", [0.55, 0.0, 0.15], [0, 0, 0, 1]),
            pose_stamped("camera", [0.55, 0.0, 0.15], [0, 0, 0, 1]),
        ],
    )
    handle = ros.wait(client.send_goal_async(goal), 30.0)
    result = ros.wait(handle.get_result_async(), 60.0).result
    assert result.status == STATUS_INVALID and "refused: target_poses[1].header.frame_id" in result.message, (
        result.message
    )


def test_the_joint_names_parameter_names_the_robots_joints_in_the_trajectory(ros_nodes, ros) -> None:
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    def set_names(names: list[str]) -> None:
        value = ParameterValue(type=ParameterType.PARAMETER_STRING_ARRAY, string_array_value=names)
        answer = ros.call(
            SetParameters,
            f"/{PLANNER.name}/set_parameters",
            SetParameters.Request(parameters=[Parameter(name="joint_names", value=value)]),
        )
        assert all(r.successful for r in answer.results), answer

    robot = [f"fr3_joint{i}" for i in range(1, 8)]
    received = ros.subscribe(JointTrajectory, f"/{PLANNER.name}/joint_trajectory", LATCHED)
    set_names(robot)
    try:
        response = ros.call(TransferToDelta, SERVICE, _request(delta_target=f64(NEAR)), timeout=600.0)
    finally:
        set_names([])
    assert response.status == STATUS_OK, response.message
    ros.wait_for(
        lambda: received and list(received[-1].joint_names) == robot, 30.0, "a JointTrajectory under the robot's names"
    )
    assert read_joint_trajectory(response.bag_path) == _record(received[-1])
