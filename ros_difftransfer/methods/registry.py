"""The method registry: every transfer method behind one signature, in one table (`METHODS`).

A method is a function ``run(problem) -> RunResult``: it gets the source record (A_source and
the Δs it solves), Δs_target, a solver port (``ros_difftransfer.search.solver``: in this process or
through the ROS nodes), the run's resolved config, the seed and the callbacks, and returns an
unjudged :class:`~ros_difftransfer.search.result.RunResult`; ``transfer.run.run_transfer`` refines,
judges and records it. A new method is one new file in this folder and one row of `METHODS`.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ros_difftransfer.bags.records import ActionRecord
from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.search.result import HopLog, RunResult
from ros_difftransfer.search.solver import SolverPort
from ros_difftransfer.tasks import Task


@dataclass(frozen=True)
class Problem:
    """One transfer to solve: everything a method may use."""

    task: Task
    source: ActionRecord
    target: np.ndarray
    port: SolverPort
    config: PathSearchConfig
    seed: int = 0
    on_hop: Callable[[HopLog], None] | None = None
    should_stop: Callable[[], bool] | None = None

    @property
    def stopped(self) -> bool:
        return self.should_stop is not None and self.should_stop()

    def report(self, hop: HopLog) -> None:
        """Hand one attempt to the caller's `on_hop`."""
        if self.on_hop is not None:
            self.on_hop(hop)

    def attempt(self, iterations: int, loss: float, distance: float, reached: bool) -> HopLog:
        """The attempt of a method that goes straight at the target, logged (`report`)."""
        hop = HopLog(
            hop_index=0,
            delta=self.target,
            iterations=iterations,
            loss=loss,
            distance=distance,
            accepted=bool(reached),
            q_value=float("nan"),
            depth=1,
        )
        self.report(hop)
        return hop

    def straight_result(
        self,
        method: str,
        hops: list[HopLog],
        actions: np.ndarray,
        reason: str,
        rollouts: int,
        t0: float,
        config: dict[str, Any] | None = None,
    ) -> RunResult:
        """The unjudged result of a method whose last attempt `hops[-1]` went straight at the
        target: reached when that attempt was accepted (the path ends there), else `reason`."""
        reached = bool(hops) and hops[-1].accepted
        source, target = self.source.delta, self.target
        return RunResult.of_hops(
            method=method,
            seed=self.seed,
            delta_target=target,
            success=bool(reached),
            reason="reached target" if reached else reason,
            actions=actions,
            path=[source, target] if reached else [source],
            hops=hops,
            rollouts=rollouts,
            wall_s=time.perf_counter() - t0,
            config=self.config.to_dict() if config is None else config,
            final_hop=len(hops) - 1 if reached else None,
        )


@dataclass(frozen=True)
class Method:
    """A method of the registry: its name, where its function is, and how runs and tables treat it.

    `entry`: ``module:function`` of its ``run(problem) -> RunResult``, imported on first use, so
    that naming, listing and labelling the methods (the CLI's help, the report) loads none of
    their numerical code. `stochastic`: its result depends on the seed (the protocol runs
    several seeds). `refine`: run_transfer refines a reached target with one more gradient
    transfer step toward ε_final (the gradient methods); the others reach ε_final by their own
    means or not. `sampling_hops`: its transfer steps (and so the refinement) sample where the
    gradient is zero (`transfer_step.sampling_transfer_step`). `label`: how the tables name it.
    `from_library`: run_transfer may start it from a library's solved transfer instead of the
    source (not where what it learned offline is tied to the source's actions)."""

    name: str
    entry: str
    summary: str
    stochastic: bool
    label: str
    refine: bool = True
    sampling_hops: bool = False
    from_library: bool = True

    @property
    def run(self) -> Callable[[Problem], RunResult]:
        """The method's function (its module imported now, once)."""
        module, _, function = self.entry.partition(":")
        return getattr(importlib.import_module(module), function)


_M = "ros_difftransfer.methods."
#: Every method, the default first.
METHODS: tuple[Method, ...] = (
    Method(
        "diff-transfer",
        _M + "diff_transfer:run",
        "the default: the target first, then a Q-guided path of "
        "sub-tasks, every step sampling where the gradient is zero",
        stochastic=True,
        label="Diff-Transfer (default)",
        sampling_hops=True,
    ),
    Method(
        "diff-transfer-paper",
        _M + "algorithm2:run",
        "the paper's Algorithm 2: Q-guided path search, gradient hops",
        stochastic=True,
        label="Diff-Transfer (paper's Algorithm 2)",
    ),
    Method(
        "lambda0",
        _M + "algorithm2:run_lambda0",
        "Algorithm 2 with λ_t = 0 (the paper's ablation)",
        stochastic=True,
        label="Diff-Transfer (λ_t = 0)",
    ),
    Method(
        "direct",
        _M + "direct:run",
        "one gradient transferStep straight to the target (the paper's baseline)",
        stochastic=False,
        label="Direct Transfer",
    ),
    Method(
        "dmp",
        _M + "dmp:run",
        "the source's fingertip path as a DMP in the object's new frame, joint targets by "
        "IK (the paper's DMG baseline; no gradient)",
        stochastic=False,
        label="DMP",
        refine=False,
    ),
    Method(
        "linear",
        _M + "linear:run",
        "evenly spaced straight path of sub-tasks, gradient hops (the paper's ablation)",
        stochastic=False,
        label="Linear Interpolation",
    ),
    Method(
        "maml",
        _M + "maml.method:run",
        "first-order MAML of a two-layer MLP knot policy on 4 source tasks, fine-tuned "
        "20 epochs on the target (the paper's baseline)",
        stochastic=True,
        label="MAML",
        refine=False,
        from_library=False,
    ),
    Method(
        "cem",
        _M + "sampling_peers:run_cem",
        "cross-entropy method in the knot basis, batched rollouts (a sampling peer)",
        stochastic=True,
        label="CEM",
        refine=False,
    ),
    Method(
        "mppi",
        _M + "sampling_peers:run_mppi",
        "MPPI in the knot basis, batched rollouts (a sampling peer)",
        stochastic=True,
        label="MPPI",
        refine=False,
    ),
)
_REGISTRY: dict[str, Method] = {m.name: m for m in METHODS}
#: What a request without a method runs.
DEFAULT_METHOD = METHODS[0].name


def get_method(name: str) -> Method:
    """The method `name`; a ValueError listing the known ones otherwise."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown method {name!r}: choose one of {', '.join(_REGISTRY)}") from None


def method_names() -> tuple[str, ...]:
    """Every method's name, the default first."""
    return tuple(_REGISTRY)
