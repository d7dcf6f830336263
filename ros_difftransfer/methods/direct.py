"""Direct Transfer (the paper's baseline): one transferStep from A_source straight to Δs_target,
with the whole budget."""

from __future__ import annotations

import time

from ros_difftransfer.methods.registry import Problem
from ros_difftransfer.search.hops import StepRequest
from ros_difftransfer.search.result import RunResult


def run(problem: Problem) -> RunResult:
    """One gradient transfer step to the target, at most `budget` iterations."""
    t0 = time.perf_counter()
    source, target = problem.source.delta, problem.target
    out = problem.port.transfer_step(
        StepRequest(problem.source.actuator_targets, source, target, problem.config.budget)
    )
    hop = problem.attempt(out.iterations, out.loss, out.distance, bool(out.success))
    return problem.straight_result("direct", [hop], out.actions, out.reason, out.rollouts, t0)
