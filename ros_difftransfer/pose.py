"""The object base's pose after a task-space change Δs, in NumPy (the C-engine side).

Δs = (dx, dy, dz, droll, dpitch, dyaw): translation in the world frame, rotation
R = Rz(yaw) Ry(pitch) Rx(roll) about the base origin, applied before the source orientation
(tasks.py). The replay (:mod:`.verify`) and the demonstrations (:mod:`.demos`) place the
object with these functions; the MJX rollout has its own traced copy (``sim.base_pose``),
tested against them.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def base_rotation(quat0: np.ndarray, delta: np.ndarray) -> Rotation:
    """The base's orientation after Δs, from its source quaternion ``quat0`` (w, x, y, z)."""
    r0 = Rotation.from_quat([quat0[1], quat0[2], quat0[3], quat0[0]])
    return Rotation.from_euler("ZYX", [delta[5], delta[4], delta[3]]) * r0


def base_pose(pos0: np.ndarray, quat0: np.ndarray, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position and quaternion (w, x, y, z) of the base after Δs from its source pose."""
    x, y, z, w = base_rotation(quat0, delta).as_quat()
    return np.asarray(pos0, float) + np.asarray(delta[:3], float), np.array([w, x, y, z])


def object_to_world(pos0: np.ndarray, quat0: np.ndarray, delta: np.ndarray, point: np.ndarray) -> np.ndarray:
    """A point given in the base's frame, in world coordinates once the base is moved by Δs."""
    return np.asarray(pos0, float) + np.asarray(delta[:3], float) + base_rotation(quat0, delta).apply(point)
