"""The NumPy Δs-to-pose functions, and the MJX rollout's traced copy checked against them."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ros_difftransfer.pose import base_pose, object_to_world

RNG = np.random.default_rng(3)
DELTAS = [np.zeros(6), np.array([0.1, -0.05, 0.02, 0.0, 0.0, np.pi / 6])] + [
    np.concatenate([RNG.uniform(-0.15, 0.15, 3), RNG.uniform(-np.pi, np.pi, 3)]) for _ in range(6)]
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
    from ros_difftransfer.sim import base_pose as traced_base_pose

    pos, quat = traced_base_pose(POS0, QUAT0, delta)
    want_pos, want_quat = base_pose(POS0, QUAT0, delta)
    np.testing.assert_allclose(np.asarray(pos), want_pos, atol=1e-15)
    quat = np.asarray(quat)
    np.testing.assert_allclose(quat * np.sign(quat @ want_quat), want_quat, atol=1e-12)  # q and -q: one rotation
