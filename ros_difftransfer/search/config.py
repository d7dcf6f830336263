"""Every hyper-parameter of a run (`PathSearchConfig`), one dataclass recorded with each result.

NumPy only: the method registry, the nodes' parameter tables and the CLI read it without torch or JAX.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from ros_difftransfer.search.task_space import DEFAULT_SCALE, check_scale
from ros_difftransfer.sim.sampling_settings import Sampling


@dataclass(frozen=True)
class PathSearchConfig:
    """Every hyper-parameter of the path search, recorded with each result via `to_dict`.

    Distances are in the scaled norm ‖v / scale‖ (default 10 cm ≙ 30° ≙ 1). In the reward, L_task is divided
    by `loss_scale` (0: by 1; the runner sets it to the task's (goal - initial)², so an untouched object costs
    about λ_t = 1, one hop's worth of distance²); `c_t` is then the normalised loss of a typical successful
    hop. `learning_rate`, `eps_t` (0: the task's defaults) and `knots` belong to the transfer step; they live
    here so one config records the run. `eps_final` (0: the task's default; ≥ eps_t: off) is the runner's:
    once the target is reached at eps_t, one more transfer step at the target refines it toward eps_final,
    within n_epoch and the budget, its iterations counted in N. `target_first`: when Δs_target is among a
    sub-task's candidates it is tried before the Q-ranked ones (a goal bias): Q depends on x alone, so one
    failed attempt at the target from far away would otherwise rank the target low from every later, nearer
    sub-task. `population`, `elites`, `sigma` (joint-target radians per knot), `generations` and `temperature`
    belong to the sampling peers (``ros_difftransfer.sim.sampling``); `hop_population`, `line_steps` (with
    `elites` and `sigma`) to the default method's sampling transfer steps, `probe_iterations` to its first
    attempt straight at the target. `parallel_candidates` = k > 1: each step of the search tries the k
    best-ranked candidates of the current sub-task as one batch (``HopsFn``) and continues from the
    best-ranked success; each of those hops gets at most min(n_epoch, budget left / k) iterations, and every
    one of their iterations counts in N. `replans` is the runner's: how many times a stochastic method's run
    starts again with another seed when its MJX success fails the C-engine replay (``run.run_transfer``).
    """

    n_candidates: int = 8
    eps_sample: float = 0.5
    eps_pose: float = 1e-6
    lambda_t: float = 1.0
    lambda_d: float = 1.0
    c_t: float = 1e-4
    loss_scale: float = 0.0
    hidden: tuple[int, ...] = (64, 64)
    lr_pretrain: float = 1e-2
    lr_finetune: float = 1e-3
    pretrain_samples: int = 2048
    pretrain_epochs: int = 200
    pretrain_batch: int = 256
    finetune_steps: int = 10
    budget: int = 1500
    n_epoch: int = 60
    max_depth: int = 64
    scale: tuple[float, ...] = DEFAULT_SCALE
    learning_rate: float = 0.0
    eps_t: float = 0.0
    eps_final: float = 0.0
    knots: int = 16
    target_first: bool = True
    population: int = 64
    elites: int = Sampling.elites
    sigma: float = Sampling.sigma
    generations: int = 100
    temperature: float = 0.1
    hop_population: int = Sampling.population
    line_steps: int = Sampling.line_steps
    probe_iterations: int = 30
    parallel_candidates: int = 1
    replans: int = 2

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        object.__setattr__(self, "scale", tuple(float(s) for s in self.scale))
        check_scale(self.scale)
        positive_ints = (
            "n_candidates",
            "pretrain_samples",
            "pretrain_batch",
            "budget",
            "n_epoch",
            "max_depth",
            "knots",
            "elites",
            "generations",
            "line_steps",
            "parallel_candidates",
        )
        for name in positive_ints:
            if int(getattr(self, name)) < 1:
                raise ValueError(f"PathSearchConfig.{name} must be >= 1, got {getattr(self, name)}")
        for name in ("pretrain_epochs", "finetune_steps", "replans"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"PathSearchConfig.{name} must be >= 0, got {getattr(self, name)}")
        for name in ("population", "hop_population"):
            if not 2 <= int(getattr(self, name)) or int(self.elites) > int(getattr(self, name)):
                raise ValueError(
                    f"PathSearchConfig.{name} must be >= 2 and >= elites ({self.elites}), got {getattr(self, name)}"
                )
        if int(self.line_steps) >= int(self.hop_population):
            raise ValueError(
                f"PathSearchConfig.line_steps must be < hop_population ({self.hop_population}), got {self.line_steps}"
            )
        if int(self.probe_iterations) < 0:
            raise ValueError(f"PathSearchConfig.probe_iterations must be >= 0, got {self.probe_iterations}")
        for name in ("eps_sample", "lr_pretrain", "lr_finetune", "sigma", "temperature"):
            if not float(getattr(self, name)) > 0:
                raise ValueError(f"PathSearchConfig.{name} must be > 0, got {getattr(self, name)}")
        for name in ("eps_pose", "lambda_t", "lambda_d", "eps_t", "eps_final", "loss_scale", "learning_rate"):
            if not float(getattr(self, name)) >= 0:
                raise ValueError(f"PathSearchConfig.{name} must be >= 0, got {getattr(self, name)}")
        if not self.hidden or min(self.hidden) < 1:
            raise ValueError(f"PathSearchConfig.hidden must be non-empty positive layer sizes, got {self.hidden}")
        if self.lambda_t == 0 and self.lambda_d == 0:
            raise ValueError("PathSearchConfig: λ_t and λ_d are both 0, so Q has nothing to rank by")

    def with_(self, **changes: Any) -> PathSearchConfig:
        """A copy with some fields changed, e.g. `config.with_(lambda_t=0.0)` for the λ_t = 0 ablation."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON/YAML-friendly dict (tuples as lists)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}


#: What each field means, in words (the planner's parameter descriptions; a new field gets a generic text).
NOTES = {
    "n_candidates": "candidates sampled per sub-task",
    "eps_sample": "sampling radius, scaled norm (10 cm = 30 deg = 1)",
    "eps_pose": "a candidate this close to the target is the target",
    "lambda_t": "reward weight of the iterations a hop costs",
    "lambda_d": "reward weight of the distance left to the target",
    "c_t": "L_task assumed for every x in the Q-network's pretraining set D_pre",
    "loss_scale": "L_task divisor in the reward; <= 0: the task's (goal - initial)^2",
    "hidden": "Q-network hidden layer sizes",
    "lr_pretrain": "Q-network pretraining learning rate",
    "lr_finetune": "Q-network fine-tuning learning rate",
    "pretrain_samples": "size of D_pre",
    "pretrain_epochs": "pretraining epochs over D_pre",
    "pretrain_batch": "pretraining batch size",
    "finetune_steps": "Q-network updates after each hop",
    "max_depth": "most sub-tasks on one path",
    "budget": "gradient iterations over all hops (a request's budget > 0 overrides it)",
    "n_epoch": "most iterations per hop",
    "scale": "dx dy dz [m] droll dpitch dyaw [rad] per unit of the scaled norm",
    "learning_rate": "transferStep's Adam learning rate; <= 0: the task's default",
    "eps_t": "transferStep's L_task threshold; <= 0: the task's default",
    "eps_final": "L_task a reached target is refined to (one more transferStep); <= 0: the task's default",
    "knots": "transferStep's piecewise-linear action basis",
    "target_first": "try the target before the Q-ranked candidates when it is within reach",
    "population": "sampling peers (cem, mppi): rollouts per generation",
    "elites": "CEM elites (the sampling peers and the sampling transfer step)",
    "sigma": "sampling perturbation, joint-target rad per knot",
    "generations": "sampling peers: most generations",
    "temperature": "MPPI temperature, as a fraction of the population's loss spread",
    "hop_population": "sampling transfer step (the default method): rollouts per batched call",
    "line_steps": "sampling transfer step: step sizes tried on the gradient's line",
    "probe_iterations": "the default method: iterations of its first attempt straight at the target",
    "parallel_candidates": "path search: hops to the k best-ranked candidates tried as one batch (1: one at a time)",
    "replans": "runs a stochastic method starts again with another seed when its MJX success fails the C replay",
}
