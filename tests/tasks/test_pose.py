"""The NumPy Δs-to-pose functions, and the MJX rollout's traced copy checked against them."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ros_difftransfer.engine.scene import scene_facts  # noqa: E402
from ros_difftransfer.tasks.pose import base_pose, object_to_world

RNG = np.random.default_rng(3)
DELTAS = [np.zeros(6), np.array([0.1, -0.05, 0.02, 0.0, 0.0, np.pi / 6])] + [
    np.concatenate([RNG.uniform(-0.15, 0.15, 3), RNG.uniform(-np.pi, np.pi, 3)]) for _ in range(6)
]
POS0 = np.array([0.55, 0.1, 0.02])
QUAT0 = Rotation.from_euler("z", 90, degrees=True).as_quat(scalar_first=True)  # (w, x, y, z)


@pytest.mark.parametrize("delta", DELTAS)
def test_base_pose_translates_in_the_world_and_rotates_yaw_pitch_roll_before_the_source(delta) -> None:
    pos, quat = base_pose(POS0, QUAT0, delta)
    np.testing.assert_allclose(pos, POS0 + delta[:3], atol=0)
    r = Rotation.from_quat(quat, scalar_first=True)
    rz, ry, rx = (Rotation.from_rotvec(a * np.eye(3)[k]) for a, k in ((delta[5], 2), (delta[4], 1), (delta[3], 0)))
    want = rz * ry * rx * Rotation.from_quat(QUAT0, scalar_first=True)
    assert r.approx_equal(want, atol=1e-12)


@pytest.mark.parametrize("delta", DELTAS)
def test_object_to_world_is_the_moved_base_frame(delta) -> None:
    point = np.array([-0.2, 0.03, 0.09])
    pos, quat = base_pose(POS0, QUAT0, delta)
    want = pos + Rotation.from_quat(quat, scalar_first=True).apply(point)
    np.testing.assert_allclose(object_to_world(POS0, QUAT0, delta, point), want, atol=1e-14)
    np.testing.assert_allclose(object_to_world(POS0, QUAT0, delta, np.zeros(3)), pos, atol=0)


@pytest.mark.parametrize("delta", DELTAS)
def test_the_mjx_rollouts_base_pose_equals_the_numpy_one(delta) -> None:
    from ros_difftransfer.sim.simulator import base_pose as traced_base_pose

    pos, quat = traced_base_pose(POS0, QUAT0, delta)
    want_pos, want_quat = base_pose(POS0, QUAT0, delta)
    np.testing.assert_allclose(np.asarray(pos), want_pos, atol=1e-15)
    quat = np.asarray(quat)
    np.testing.assert_allclose(quat * np.sign(quat @ want_quat), want_quat, atol=1e-12)  # q and -q: one rotation


FRAME_SOURCE = (np.array([0.3, -0.2, 0.1]), Rotation.from_euler("z", 45, degrees=True).as_quat())  # (x, y, z, w)


@pytest.mark.parametrize("delta", [d for d in DELTAS if abs(d[4]) < np.pi / 2 - 0.1])
def test_a_target_pose_in_another_frame_gives_back_its_delta(delta) -> None:
    from ros_difftransfer.tasks.pose import delta_of_pose, pose_of_delta

    world = (POS0, QUAT0)
    position, orientation = pose_of_delta(world, FRAME_SOURCE, delta)
    got = delta_of_pose(world, FRAME_SOURCE, (position, orientation))
    np.testing.assert_allclose(got[:3], delta[:3], atol=1e-12)
    want = Rotation.from_euler("ZYX", delta[[5, 4, 3]])
    assert Rotation.from_euler("ZYX", got[[5, 4, 3]]).approx_equal(want, atol=1e-12)
    # The frame is placed so that the source pose in it is the world's source pose.
    p0, q0 = pose_of_delta(world, FRAME_SOURCE, np.zeros(6))
    np.testing.assert_allclose(p0, FRAME_SOURCE[0], atol=1e-12)
    assert Rotation.from_quat(q0).approx_equal(Rotation.from_quat(FRAME_SOURCE[1]), atol=1e-12)


def test_moving_the_target_along_the_frames_x_moves_the_base_along_the_frames_x_in_the_world() -> None:
    from ros_difftransfer.tasks.pose import delta_of_pose

    world = (POS0, QUAT0)
    position = FRAME_SOURCE[0] + [0.1, 0.0, 0.0]
    delta = delta_of_pose(world, FRAME_SOURCE, (position, FRAME_SOURCE[1]))
    # T_wF = T_wS T_FS^-1 turns the frame's x by (90 - 45) degrees about z.
    np.testing.assert_allclose(delta, [0.1 * np.cos(np.pi / 4), 0.1 * np.sin(np.pi / 4), 0, 0, 0, 0], atol=1e-12)


@pytest.mark.parametrize(
    "frame, position, orientation, field",
    [
        ("map", [0.5, 0.0, 0.3], [0, 0, 0, 1], "header.frame_id"),
        ("world", [0.5, 0.0, 0.3], [0, 0, 0.1, 1], "pose.orientation"),
        ("world", [0.5, 0.0, 0.9], [0, 0, 0, 1], "pose.position"),
        ("world", [0.5, 0.0, 0.3], [0, 0, 0.7071068, 0.7071068], "pose.orientation"),
    ],
)
def test_a_bad_target_pose_is_refused_naming_its_field(frame, position, orientation, field) -> None:
    from ros_difftransfer.tasks import get_task
    from ros_difftransfer.tasks.pose import task_delta_of_pose

    with pytest.raises(ValueError) as err:
        task_delta_of_pose(
            get_task("open_door"), scene_facts(get_task("open_door")).base_pose0, frame, position, orientation
        )
    assert str(err.value).startswith(field + ":"), err.value


def test_a_task_pose_and_its_delta_are_inverse_at_the_hard_target() -> None:
    from ros_difftransfer.tasks import get_task
    from ros_difftransfer.tasks.pose import task_delta_of_pose, task_pose_of_delta

    for name in ("close_grill", "kitchen_microwave"):  # the microwave's base is turned in the world
        task = get_task(name)
        position, orientation = task_pose_of_delta(task, scene_facts(task).base_pose0, task.hard_target)
        got = task_delta_of_pose(task, scene_facts(task).base_pose0, "world", position, orientation)
        np.testing.assert_allclose(got, task.hard_target, rtol=0, atol=1e-12)
