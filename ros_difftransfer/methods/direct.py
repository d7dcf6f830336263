"""Direct Transfer (the paper's baseline): one transferStep from A_source straight to Δs_target,
with the whole budget."""

from __future__ import annotations

import time

from ros_difftransfer.methods.registry import Problem
from ros_difftransfer.search.hops import StepRequest
from ros_difftransfer.search.result import HopLog, RunResult


def run(problem: Problem) -> RunResult:
    """One gradient transfer step to the target, at most `budget` iterations."""
    t0 = time.perf_counter()
    source, target = problem.source.delta, problem.target
    out = problem.port.transfer_step(
        StepRequest(problem.source.actuator_targets, source, target, problem.config.budget)
    )
    hop = HopLog(
        hop_index=0,
        delta=target,
        iterations=out.iterations,
        loss=out.loss,
        distance=out.distance,
        accepted=bool(out.success),
        q_value=float("nan"),
        depth=1,
    )
    problem.report(hop)
    return RunResult.of_hops(
        method="direct",
        seed=problem.seed,
        delta_target=target,
        success=bool(out.success),
        reason="reached target" if out.success else out.reason,
        actions=out.actions,
        path=[source, target] if out.success else [source],
        hops=[hop],
        rollouts=out.rollouts,
        wall_s=time.perf_counter() - t0,
        config=problem.config.to_dict(),
        final_hop=0 if out.success else None,
    )
