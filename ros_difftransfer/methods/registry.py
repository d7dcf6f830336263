"""The method registry: every transfer method behind one signature.

A method is a function ``run(problem) -> RunResult``: it gets the source record (A_source and
the Δs it solves), Δs_target, a solver port (``ros_difftransfer.solver``: in this process or
through the ROS nodes), the run's resolved config, the seed and the callbacks, and returns an
unjudged :class:`~ros_difftransfer.result.RunResult`; ``run.run_transfer`` refines, judges
and records it. Modules register their methods at import (``methods/__init__`` imports them
all), so a new method is one new file.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ros_difftransfer.bags.records import ActionRecord
from ros_difftransfer.path_search import PathSearchConfig
from ros_difftransfer.result import HopLog, RunResult
from ros_difftransfer.solver import SolverPort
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


@dataclass(frozen=True)
class Method:
    """A registered method: its name, its function and how the protocol treats it.

    `stochastic`: its result depends on the seed (the protocol runs several seeds).
    `refine`: run_transfer refines a reached target with one more gradient transfer step
    toward ε_final (the gradient methods); the others reach ε_final by their own means or not.
    `sampling_hops`: its transfer steps (and so the refinement) sample where the gradient is
    zero (`transfer_step.sampling_transfer_step`).
    `label`: how the tables name it; `paper`: the paper's name for it, if the paper has it.
    `from_library`: run_transfer may start it from a library's solved transfer instead of the
    source (not where what it learned offline is tied to the source's actions)."""

    name: str
    run: Callable[[Problem], RunResult]
    summary: str
    stochastic: bool
    refine: bool = True
    sampling_hops: bool = False
    label: str = ""
    paper: str = ""
    from_library: bool = True


_REGISTRY: dict[str, Method] = {}


def register(method: Method) -> Method:
    """Add `method` to the registry (a name may be registered once)."""
    if method.name in _REGISTRY:
        raise ValueError(f"method {method.name!r} is registered twice")
    _REGISTRY[method.name] = method
    return method


def get_method(name: str) -> Method:
    """The registered method `name`; a ValueError listing the known ones otherwise."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown method {name!r}: choose one of {', '.join(_REGISTRY)}") from None


def method_names() -> tuple[str, ...]:
    """Every registered method's name, in registration order (the default first)."""
    return tuple(_REGISTRY)
