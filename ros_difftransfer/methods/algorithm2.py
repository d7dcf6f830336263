"""The paper's Diff-Transfer as it describes it (Algorithm 2), and its λ_t = 0 ablation.

Q-network guided path search over sub-tasks (``ros_difftransfer.search.path_search``), every hop one
gradient transferStep (Algorithm 1) through the solver port.
"""

from __future__ import annotations

import dataclasses

from ros_difftransfer.methods.registry import Problem
from ros_difftransfer.search.path_search import path_search, subtask_bounds
from ros_difftransfer.search.result import RunResult


def run(problem: Problem) -> RunResult:
    """Algorithm 2 from A_source to Δs_target with the problem's config."""
    source = problem.source.delta
    return path_search(
        source,
        problem.target,
        problem.source.actuator_targets,
        problem.port.transfer_step,
        bounds=subtask_bounds(problem.task, source, problem.target),
        config=problem.config,
        seed=problem.seed,
        on_hop=problem.on_hop,
        should_stop=problem.should_stop,
        hops_fn=problem.port.transfer_steps,
    )


def run_lambda0(problem: Problem) -> RunResult:
    """Algorithm 2 with λ_t = 0 in the reward: Q ranks by distance to the target alone."""
    return run(dataclasses.replace(problem, config=problem.config.with_(lambda_t=0.0)))
