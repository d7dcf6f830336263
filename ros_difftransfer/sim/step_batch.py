"""K transfer steps as one: each a generator of simulator requests, driven in lockstep with one
batched gradient and one batched rollout per iteration for all."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Generator, Sequence
from typing import Any

import numpy as np

from ros_difftransfer.sim.lockstep import BatchShapes, Lockstep, LockstepStats, SimRequest, default_ratio
from ros_difftransfer.sim.sampling_settings import Sampling
from ros_difftransfer.sim.sampling_step import sampling_step
from ros_difftransfer.sim.simulator import Simulator
from ros_difftransfer.sim.transfer_step import DEFAULT_KNOTS, DEFAULT_N_EPOCH, StepOptions, TransferResult, plain_step


def step_generator(
    sim: Any, actions_init: np.ndarray, delta_next: np.ndarray, *, sampling: Sampling | None = None, **options: Any
) -> Generator[SimRequest, Any, TransferResult]:
    """The generator of one transfer step: the paper's (`sampling` None) or the sampling one;
    `options` are :class:`StepOptions`' (n_epoch, learning_rate, eps_t, knots, should_stop)."""
    return _step(sim, actions_init, delta_next, StepOptions(**options), sampling)


def _step(
    sim: Any, actions_init: np.ndarray, delta_next: np.ndarray, options: StepOptions, sampling: Sampling | None
) -> Generator[SimRequest, Any, TransferResult]:
    """`step_generator` with its options given as one StepOptions."""
    if sampling is None:
        return plain_step(sim, actions_init, delta_next, options)
    return sampling_step(sim, actions_init, delta_next, options, sampling)


def _per_element(value: Any, k: int, name: str, scalar: tuple[type, ...]) -> list[Any]:
    """`value` as k per-element values: a scalar (or None) broadcast, else a sequence of k."""
    if value is None or isinstance(value, scalar):
        return [value] * k
    values = list(value)
    if len(values) != k:
        raise ValueError(f"transfer_step_batch: {name} has {len(values)} values for {k} elements")
    return values


def transfer_step_batch(
    sim: Simulator,
    actions_init: Sequence[np.ndarray] | np.ndarray,
    delta_next: Sequence[Any] | np.ndarray,
    *,
    n_epoch: int | Sequence[int] = DEFAULT_N_EPOCH,
    learning_rate: float | None = None,
    eps_t: float | None | Sequence[float | None] = None,
    knots: int = DEFAULT_KNOTS,
    sampling: Sampling | None | Sequence[Sampling | None] = None,
    should_stop: Callable[[], bool] | None = None,
    shapes: BatchShapes | None = None,
    stats: LockstepStats | None = None,
) -> list[TransferResult]:
    """K transfer steps together: element i adapts `actions_init[i]` to `delta_next[i]`.

    Each element is the step that `transfer_step` (its `sampling` None) or
    `sampling_transfer_step` runs, with its own n_epoch, ε_t, sampling settings, Adam state,
    backoff and stopping; every iteration gathers the pending gradients of all elements into
    one vmapped value_and_grad and their rollouts (and judging replays) into one batched
    rollout (``lockstep.Lockstep``), so an element's result is the one its separate step gives
    (up to the last bits where vmapped XLA rounds differently). `n_epoch`, `eps_t` and
    `sampling` are one value for all or one per element. `shapes`: the padded batch sizes
    (default: width K, the largest population as the rollout unit, the backend's ratio);
    `stats`, if given, gets what was called added to it.
    """
    actions = [np.asarray(a, float) for a in actions_init]
    deltas = [np.asarray(d, float) for d in delta_next]
    k = len(actions)
    if len(deltas) != k:
        raise ValueError(f"transfer_step_batch: {k} action sequences but {len(deltas)} deltas")
    if k == 0:
        return []
    epochs = _per_element(n_epoch, k, "n_epoch", (int, np.integer))
    epss = _per_element(eps_t, k, "eps_t", (float, int, np.floating))
    samplings = _per_element(sampling, k, "sampling", (Sampling,))
    if shapes is None:
        unit = max((s.population for s in samplings if s is not None), default=1)
        shapes = BatchShapes(k, unit, default_ratio(k))
    shared = StepOptions(learning_rate=learning_rate, knots=knots, should_stop=should_stop)
    gens = [
        _step(sim, a, d, dataclasses.replace(shared, n_epoch=int(n), eps_t=e), smp)
        for a, d, n, e, smp in zip(actions, deltas, epochs, epss, samplings, strict=True)
    ]
    engine = Lockstep(sim, shapes)
    jobs = [engine.add(g) for g in gens]
    engine.run()
    if stats is not None:
        for name, value in engine.stats.__dict__.items():
            setattr(stats, name, getattr(stats, name) + value)
    for job in jobs:
        if job.error is not None:
            raise job.error
    return [job.result for job in jobs]
