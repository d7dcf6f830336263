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
    StepRequest,
    check_outcome,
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

    hops: list[HopLog] = []
    path = [source]
    n_iter = rollouts = 0
    final_hop: int | None = None

    def result(success: bool, reason: str) -> RunResult:
        return RunResult.of_hops(
            method=METHOD_LINEAR,
            seed=seed,
            delta_target=target,
            success=success,
            reason=reason,
            actions=actions,
            path=path,
            hops=hops,
            rollouts=rollouts,
            wall_s=time.perf_counter() - start,
            config=config.to_dict(),
            final_hop=final_hop,
        )

    for depth, x in enumerate(waypoints, start=1):
        if should_stop is not None and should_stop():
            return result(False, REASON_STOPPED)
        budget_left = config.budget - n_iter
        if budget_left <= 0:
            return result(False, REASON_BUDGET)
        max_iterations = min(config.n_epoch, budget_left)
        outcome = hop_fn(StepRequest(actions.copy(), path[-1].copy(), x.copy(), max_iterations))
        iterations, loss, success, hop_actions = check_outcome(outcome, x, max_iterations)
        n_iter += iterations
        rollouts += int(outcome.rollouts)
        log = HopLog(
            hop_index=len(hops),
            delta=x,
            iterations=iterations,
            loss=loss,
            distance=float(outcome.distance),
            accepted=success,
            q_value=math.nan,
            depth=depth,
        )
        hops.append(log)
        if on_hop is not None:
            on_hop(log)
        if not success:
            return result(False, REASON_HOP_FAILED)
        actions, final_hop = hop_actions, log.hop_index
        path.append(x)
    return result(True, REASON_REACHED)
