"""The task space as the search measures it: checked vectors and bounds, and the scaled norm.

A task point is Δs (6 numbers), followed for a shape task by its k shape parameters σ
(``tasks.Task.dim`` = 6 + k); the scale then has 6 + k entries too.

NumPy only (the Q-network, the path search and its config share these without torch).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

Bounds = tuple[np.ndarray, np.ndarray]
DIM = 6
#: 10 cm ≙ 30° ≙ 1 unit of the scaled task-space norm.
DEFAULT_SCALE: tuple[float, ...] = (0.1, 0.1, 0.1, 0.5236, 0.5236, 0.5236)


def as_delta(x: Sequence[float] | np.ndarray, name: str = "Δs") -> np.ndarray:
    """`x` as a finite float64 task point (6 + k,): Δs, then k >= 0 shape values; or a
    ValueError naming `name`."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1 or arr.size < DIM:
        raise ValueError(
            f"{name} must have shape ({DIM} + k,) = (dx, dy, dz, droll, dpitch, dyaw, then k shape values), "
            f"got {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def check_bounds(bounds: tuple[Sequence[float] | np.ndarray, Sequence[float] | np.ndarray]) -> Bounds:
    """Task-space bounds (low, high) as float arrays of shape (6 + k,), with low <= high."""
    if len(bounds) != 2:
        raise ValueError(f"bounds must be a pair (low, high) of task points, got {len(bounds)} items")
    low, high = as_delta(bounds[0], "bounds low"), as_delta(bounds[1], "bounds high")
    if low.shape != high.shape:
        raise ValueError(f"bounds low and high must have the same length, got {low.size} and {high.size}")
    if np.any(low > high):
        bad = np.flatnonzero(low > high).tolist()
        raise ValueError(f"bounds low must be <= high in every dimension; violated in dims {bad}")
    return low, high


def check_scale(scale: Sequence[float] | np.ndarray) -> np.ndarray:
    """The task-space scale (6 + k,) with every entry > 0 (it divides a task point in the scaled norm)."""
    arr = as_delta(scale, "scale")
    if np.any(arr <= 0):
        raise ValueError(f"scale entries must be > 0 (units per 1 of the scaled norm), got {arr.tolist()}")
    return arr


def scaled_norm(v: np.ndarray, scale: Sequence[float] | np.ndarray) -> float | np.ndarray:
    """‖v / scale‖ over the last axis: the task-space distance (10 cm ≙ 30° ≙ 1 by default)."""
    return np.linalg.norm(np.asarray(v, dtype=float) / np.asarray(scale, dtype=float), axis=-1)


def point_scale(scale: Sequence[float] | np.ndarray, shape_scales: Sequence[float]) -> tuple[float, ...]:
    """The scale of a task's points: Δs's six (`scale`'s first six), then one per shape parameter
    (`shape_scales`); a scale that already has them all is kept."""
    s = tuple(float(v) for v in scale)
    if len(s) == DIM + len(shape_scales):
        return s
    return s[:DIM] + tuple(float(v) for v in shape_scales)
