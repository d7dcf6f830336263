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
from ros_difftransfer.search.result import HopLog, RunResult
from ros_difftransfer.sim.sampling import KnotSpace, SampleResult, cem, mppi


def _result(problem: Problem, name: str, out: SampleResult, t0: float) -> RunResult:
    source, target = problem.source.delta, problem.target
    reached = out.loss <= problem.config.eps_t
    hop = HopLog(
        hop_index=0,
        delta=target,
        iterations=out.generations,
        loss=out.loss,
        distance=problem.task.distance(out.q_final) if np.isfinite(out.q_final) else float("nan"),
        accepted=bool(reached),
        q_value=float("nan"),
        depth=1,
    )
    problem.report(hop)
    return RunResult.of_hops(
        method=name,
        seed=problem.seed,
        delta_target=target,
        success=bool(reached),
        reason="reached target" if reached else out.reason,
        actions=out.actions if reached else problem.source.actuator_targets,
        path=[source, target] if reached else [source],
        hops=[hop],
        rollouts=out.rollouts,
        wall_s=time.perf_counter() - t0,
        config=problem.config.to_dict(),
        final_hop=0 if reached else None,
    )


def _space(problem: Problem) -> KnotSpace:
    port = problem.port
    return KnotSpace.around(
        problem.source.actuator_targets, problem.config.knots, port.ctrl_low, port.ctrl_high, problem.task.robot.scale
    )


def run_cem(problem: Problem) -> RunResult:
    """CEM from A_source to Δs_target (population, elites, σ and generations from the config)."""
    t0, cfg = time.perf_counter(), problem.config
    out = cem(
        problem.port.rollout_batch,
        _space(problem),
        problem.target,
        cfg.eps_final,
        population=cfg.population,
        elites=cfg.elites,
        sigma=cfg.sigma,
        generations=min(cfg.generations, cfg.budget),
        rng=np.random.default_rng(problem.seed),
        should_stop=problem.should_stop,
    )
    return _result(problem, "cem", out, t0)


def run_mppi(problem: Problem) -> RunResult:
    """MPPI from A_source to Δs_target (population, σ, temperature and generations from the config)."""
    t0, cfg = time.perf_counter(), problem.config
    out = mppi(
        problem.port.rollout_batch,
        _space(problem),
        problem.target,
        cfg.eps_final,
        population=cfg.population,
        sigma=cfg.sigma,
        temperature=cfg.temperature,
        generations=min(cfg.generations, cfg.budget),
        rng=np.random.default_rng(problem.seed),
        should_stop=problem.should_stop,
    )
    return _result(problem, "mppi", out, t0)
