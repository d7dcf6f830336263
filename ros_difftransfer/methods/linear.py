"""Linear Interpolation (the paper's ablation): evenly spaced sub-tasks on the straight line from
Δs_source to Δs_target, one gradient transferStep each, no Q-network."""

from __future__ import annotations

from ros_difftransfer.methods.registry import Method, Problem, register
from ros_difftransfer.path_search import linear_interpolation
from ros_difftransfer.result import RunResult


def run(problem: Problem) -> RunResult:
    return linear_interpolation(problem.source.delta, problem.target, problem.source.actuator_targets,
                                problem.port.transfer_step, problem.config, seed=problem.seed,
                                on_hop=problem.on_hop, should_stop=problem.should_stop)


register(Method("linear", run, "evenly spaced straight path of sub-tasks, gradient hops (the paper's ablation)",
                stochastic=False, label="Linear Interpolation", paper="Linear Interpolation"))
