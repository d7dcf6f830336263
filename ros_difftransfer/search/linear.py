"""Linear Interpolation (the paper's ablation): evenly spaced sub-tasks on the straight line from
Δs_source to Δs_target, one transfer step each, no Q-network."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.search.hops import (
    METHOD_LINEAR,
    REASON_BUDGET,
    REASON_HOP_FAILED,
    REASON_REACHED,
    REASON_STOPPED,
    HopFn,
    SearchRecord,
    StepRequest,
    check_search_inputs,
)
from ros_difftransfer.search.result import HopLog, RunResult
from ros_difftransfer.search.task_space import scaled_norm


def linear_interpolation(
    delta_source: np.ndarray,
    delta_target: np.ndarray,
    actions_source: np.ndarray,
    hop_fn: HopFn,
    config: PathSearchConfig = PathSearchConfig(),
    seed: int = 0,
    on_hop: Callable[[HopLog], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> RunResult:
    """The Linear Interpolation ablation: evenly spaced waypoints on the straight line, no Q.

    Spacing is the largest even step <= eps_sample in the scaled norm; one hop per waypoint,
    each warm-started from the previous one. A failed hop ends the run ("hop failed"). The
    search is deterministic; `seed` is only recorded.
    """
    start = time.perf_counter()
    source, target, actions = check_search_inputs(delta_source, delta_target, actions_source)
    scale = np.asarray(config.scale)
    total = float(scaled_norm(target - source, scale))
    waypoints: list[np.ndarray] = []
    if total > config.eps_pose:
        n_hops = math.ceil(total / config.eps_sample)
        if n_hops > 1 and total / (n_hops - 1) <= config.eps_sample:
            n_hops -= 1
        waypoints = [source + (target - source) * (i / n_hops) for i in range(1, n_hops)] + [target.copy()]

    record = SearchRecord(METHOD_LINEAR, seed, target, config, actions, [source], on_hop, start)
    for depth, x in enumerate(waypoints, start=1):
        if should_stop is not None and should_stop():
            return record.result(False, REASON_STOPPED)
        budget_left = config.budget - record.iterations
        if budget_left <= 0:
            return record.result(False, REASON_BUDGET)
        max_iterations = min(config.n_epoch, budget_left)
        outcome = hop_fn(StepRequest(record.actions.copy(), record.path[-1].copy(), x.copy(), max_iterations))
        iterations, loss, success, hop_actions = record.count(outcome, x, max_iterations)
        log = record.log(x, iterations, loss, outcome.distance, success, math.nan, depth)
        if not success:
            return record.result(False, REASON_HOP_FAILED)
        record.reach(hop_actions, [*record.path, x], log.hop_index)
    return record.result(True, REASON_REACHED)
