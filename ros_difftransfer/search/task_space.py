"""The task space Δs as the search measures it: checked vectors and bounds, and the scaled norm.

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
    """`x` as a finite float64 array of shape (6,), or a ValueError naming `name`."""
    arr = np.asarray(x, dtype=float)
    if arr.shape != (DIM,):
        raise ValueError(f"{name} must have shape ({DIM},) = (dx, dy, dz, droll, dpitch, dyaw), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def check_bounds(bounds: tuple[Sequence[float] | np.ndarray, Sequence[float] | np.ndarray]) -> Bounds:
    """Task-space bounds (low, high) as float arrays of shape (6,), with low <= high."""
    if len(bounds) != 2:
        raise ValueError(f"bounds must be a pair (low, high) of 6-vectors, got {len(bounds)} items")
    low, high = as_delta(bounds[0], "bounds low"), as_delta(bounds[1], "bounds high")
    if np.any(low > high):
        bad = np.flatnonzero(low > high).tolist()
        raise ValueError(f"bounds low must be <= high in every dimension; violated in dims {bad}")
    return low, high


def check_scale(scale: Sequence[float] | np.ndarray) -> np.ndarray:
    """The task-space scale (6,) with every entry > 0 (it divides Δs in the scaled norm)."""
    arr = as_delta(scale, "scale")
    if np.any(arr <= 0):
        raise ValueError(f"scale entries must be > 0 (units per 1 of the scaled norm), got {arr.tolist()}")
    return arr


def scaled_norm(v: np.ndarray, scale: Sequence[float] | np.ndarray) -> float | np.ndarray:
    """‖v / scale‖ over the last axis: the task-space distance (10 cm ≙ 30° ≙ 1 by default)."""
    return np.linalg.norm(np.asarray(v, dtype=float) / np.asarray(scale, dtype=float), axis=-1)
