"""The sampling peers on the same simulator: CEM and MPPI straight from A_source to Δs_target.

One sampling run in the knot basis that transfer_step optimises (``ros_difftransfer.sim.sampling``),
every generation one batched rollout through the solver port, until L_task ≤ ε_final or the
generations (at most the budget N) run out. N counts generations; the cost account counts every rollout. They reach
ε_final by sampling, so run_transfer does not refine them with gradients.
"""

from __future__ import annotations

import time

import numpy as np

from ros_difftransfer.methods.registry import Problem
from ros_difftransfer.search.result import RunResult
from ros_difftransfer.sim.sampling import CEM, MPPI, KnotSpace, UpdateRule, sample


def _sample(problem: Problem, name: str, rule: UpdateRule) -> RunResult:
    """A sampling run with `rule` (CEM or MPPI) from A_source to Δs_target, at most the budget's
    generations, then its one attempt as the run's result."""
    t0, cfg = time.perf_counter(), problem.config
    port = problem.port
    space = KnotSpace.around(
        problem.source.actuator_targets, cfg.knots, port.ctrl_low, port.ctrl_high, problem.task.robot.scale
    )
    out = sample(
        port.rollout_batch,
        space,
        problem.target,
        cfg.eps_final,
        rule,
        population=cfg.population,
        sigma=cfg.sigma,
        generations=min(cfg.generations, cfg.budget),
        rng=np.random.default_rng(problem.seed),
        should_stop=problem.should_stop,
    )
    reached = out.loss <= cfg.eps_t
    distance = problem.task.distance(out.q_final) if np.isfinite(out.q_final) else float("nan")
    hop = problem.attempt(out.generations, out.loss, distance, reached)
    actions = out.actions if reached else problem.source.actuator_targets
    return problem.straight_result(name, [hop], actions, out.reason, out.rollouts, t0)


def run_cem(problem: Problem) -> RunResult:
    """CEM from A_source to Δs_target (population, elites, σ and generations from the config)."""
    return _sample(problem, "cem", CEM(problem.config.elites))


def run_mppi(problem: Problem) -> RunResult:
    """MPPI from A_source to Δs_target (population, σ, temperature and generations from the config)."""
    return _sample(problem, "mppi", MPPI(problem.config.temperature))
