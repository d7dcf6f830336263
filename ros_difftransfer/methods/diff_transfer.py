"""Diff-Transfer as this project runs it by default: the target first, a path of sub-tasks when
that stalls, and transfer steps that sample where the gradient is zero.

1. Probe: one `sampling_transfer_step` from A_source straight to Δs_target with at most
   `probe_iterations` iterations, toward ε_final (it counts as reached at ε_t). Where the
   source actions already touch the moved object this is Direct Transfer with a line search,
   and where they do not its sampling finds contact.
2. If the probe stalls: the paper's Q-guided path search (Algorithm 2) from the source, every
   hop a `sampling_transfer_step`, within the budget the probe left.
The probe is logged as the first hop (its iterations count in N); run_transfer then refines a
target the probe or the search reached, unless it is already within ε_final, with the same
step. The paper's plain Algorithm 2 is the method ``diff-transfer-paper``.
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections.abc import Sequence

import numpy as np

from ros_difftransfer.methods.registry import Problem
from ros_difftransfer.search.hops import HopOutcome, StepRequest
from ros_difftransfer.search.path_search import path_search, subtask_bounds
from ros_difftransfer.search.result import HopLog, RunResult
from ros_difftransfer.sim.sampling_settings import Sampling


def sampling_of(problem: Problem, hop_index: int) -> Sampling:
    """The sampling settings of hop `hop_index` of this run: its config, a seed of its own."""
    cfg = problem.config
    seed = int(np.random.SeedSequence([problem.seed, hop_index]).generate_state(1)[0])
    return Sampling(
        population=cfg.hop_population, elites=cfg.elites, sigma=cfg.sigma, line_steps=cfg.line_steps, seed=seed
    )


class SamplingHops:
    """The port's transfer step with sampling, each hop seeded by its place in the run: one at a
    time (a HopFn) or several as one batch (`batch`, a HopsFn), from one count."""

    def __init__(self, problem: Problem, first_index: int = 0) -> None:
        self.problem = problem
        self.counter = itertools.count(first_index)

    def __call__(self, step: StepRequest) -> HopOutcome:
        return self.problem.port.transfer_step(self._seeded(step))

    def batch(self, steps: Sequence[StepRequest]) -> list[HopOutcome]:
        return self.problem.port.transfer_steps([self._seeded(s) for s in steps])

    def _seeded(self, step: StepRequest) -> StepRequest:
        return dataclasses.replace(step, sampling=sampling_of(self.problem, next(self.counter)))


def sampling_hops(problem: Problem, first_index: int = 0) -> SamplingHops:
    """The port's transfer step with sampling, each call seeded by its place in the run."""
    return SamplingHops(problem, first_index)


def run(problem: Problem) -> RunResult:
    """Probe the target with a sampling transfer step; plan a path of sub-tasks if it stalls."""
    t0, cfg = time.perf_counter(), problem.config
    source, target = problem.source.delta, problem.target
    a0 = problem.source.actuator_targets
    probe_budget = min(cfg.probe_iterations, cfg.budget)
    probe: list[HopLog] = []
    probe_rollouts = 0
    if probe_budget > 0:
        # The probe goes on to ε_final within its own iterations once it has reached ε_t, so a
        # target reached there needs no separate refinement step (a fresh batch and a replay).
        refine_to = cfg.eps_final if 0 < cfg.eps_final < cfg.eps_t else None
        out = sampling_hops(problem)(StepRequest(a0, source, target, probe_budget, refine_to))
        reached = bool(out.success) or (refine_to is not None and out.loss <= cfg.eps_t)
        probe, probe_rollouts = [problem.attempt(out.iterations, out.loss, out.distance, reached)], int(out.rollouts)
        if reached:
            return problem.straight_result("diff-transfer", probe, out.actions, "", probe_rollouts, t0)
    budget_left = cfg.budget - sum(h.iterations for h in probe)
    if budget_left < 1 or problem.stopped:
        reason = "stopped" if problem.stopped else "budget exhausted"
        return problem.straight_result("diff-transfer", probe, a0, reason, probe_rollouts, t0)
    left = dataclasses.replace(cfg, budget=budget_left)

    def on_hop(hop: HopLog) -> None:
        problem.report(dataclasses.replace(hop, hop_index=hop.hop_index + len(probe)))

    hops = sampling_hops(problem, first_index=len(probe))
    res = path_search(
        source,
        target,
        a0,
        hops,
        bounds=subtask_bounds(problem.task, source, target),
        config=left,
        seed=problem.seed,
        on_hop=on_hop,
        should_stop=problem.should_stop,
        hops_fn=hops.batch,
    )
    hops = probe + [dataclasses.replace(h, hop_index=h.hop_index + len(probe)) for h in res.hops]
    return dataclasses.replace(
        res,
        hops=hops,
        iterations=sum(h.iterations for h in hops),
        rollouts=res.rollouts + probe_rollouts,
        rejected=sum(not h.accepted for h in hops),
        subtasks=sum(h.accepted for h in hops),
        config=cfg.to_dict(),
        wall_s=time.perf_counter() - t0,
        final_hop=None if res.final_hop is None else res.final_hop + len(probe),
    )
