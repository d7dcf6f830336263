"""Linear Interpolation (the paper's ablation): evenly spaced sub-tasks on the straight line from
Δs_source to Δs_target, one gradient transferStep each, no Q-network."""

from __future__ import annotations

from ros_difftransfer.methods.registry import Problem
from ros_difftransfer.search.linear import linear_interpolation
from ros_difftransfer.search.result import RunResult


def run(problem: Problem) -> RunResult:
    return linear_interpolation(
        problem.source.delta,
        problem.target,
        problem.source.actuator_targets,
        problem.port.transfer_step,
        problem.config,
        seed=problem.seed,
        on_hop=problem.on_hop,
        should_stop=problem.should_stop,
    )
