"""Sub-task path search in the task space Δs (paper, Algorithm 2) and its ablations.

Δs = (dx, dy, dz [m], droll, dpitch, dyaw [rad]). A path P = [Δs_source, ..., Δs_target] is
built hop by hop: from the current sub-task Δs_i, n candidates are sampled in the scaled ball
‖Δs_i - x‖ < eps_sample, ranked by the Q-network's estimated loss, and the best one is tried
with the injected transfer step warm-started from Δs_i's actions. A success pushes a new
sub-task, a failure drops the candidate, an exhausted sub-task is popped (backtracking).

The transfer step (differentiable physics) is injected as `hop_fn`, so this module is pure:
no ROS, no JAX. Every attempt, accepted or not, counts towards the iteration budget N. Both
searches return an unjudged :class:`~ros_difftransfer.search.result.RunResult`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.search.hops import (
    METHOD_DIFF_TRANSFER,
    REASON_BUDGET,
    REASON_EXHAUSTED,
    REASON_MAX_DEPTH,
    REASON_REACHED,
    REASON_STOPPED,
    HopFn,
    HopsFn,
    SearchRecord,
    StepRequest,
    check_search_inputs,
)
from ros_difftransfer.search.q_network import QPlanner
from ros_difftransfer.search.result import HopLog, RunResult
from ros_difftransfer.search.task_space import as_delta, check_bounds, scaled_norm
from ros_difftransfer.tasks import Task

#: Several transfer steps run as one batch: their outcomes, in order.


@dataclass
class _Frame:
    """One sub-task on the search stack: its Δs, actions, depth and untried candidates."""

    delta: np.ndarray
    actions: np.ndarray
    depth: int
    path: list[np.ndarray]
    candidates: list[np.ndarray] = field(default_factory=list)


def subtask_bounds(task: Task, source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The task space the sub-tasks are sampled in: the task's bounds, with each coordinate in
    which the target equals the source held there (zero width). A pose change in x, y and yaw
    (RLBench's variations) is searched in those three, not in z, roll and pitch as well."""
    low, high = task.bounds
    fixed = np.isclose(source, target, atol=1e-9)
    return np.where(fixed, target, low), np.where(fixed, target, high)


def sample_candidates(
    center: np.ndarray,
    n: int,
    eps_sample: float,
    scale: np.ndarray,
    bounds: tuple[np.ndarray, np.ndarray],
    rng: np.random.Generator,
) -> np.ndarray:
    """n points uniform in the scaled ball ‖center - x‖ < eps_sample, inside the bounds.

    Dimensions whose bounds have zero width are fixed at that value. Points outside the bounds
    are rejected and redrawn; after a bounded number of rounds (centre in a tight corner) the
    rest are clipped, which keeps them inside the ball because the box is convex.
    """
    low, high = bounds
    free = high > low
    k = int(free.sum())
    base = np.where(free, center, low)
    if k == 0:
        return np.repeat(base[None], n, axis=0)
    accepted = np.empty((0, center.size))
    points = accepted
    for _ in range(32):
        direction = rng.standard_normal((4 * n, k))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        radius = eps_sample * rng.random(4 * n) ** (1.0 / k)
        points = np.repeat(base[None], 4 * n, axis=0)
        points[:, free] += direction * radius[:, None] * scale[free]
        accepted = np.concatenate([accepted, points[np.all((points >= low) & (points <= high), axis=1)]])
        if len(accepted) >= n:
            return accepted[:n]
    return np.concatenate([accepted, np.clip(points[: n - len(accepted)], low, high)])


def _seed_streams(seed: int) -> tuple[np.random.Generator, np.random.Generator, int]:
    """Independent streams from one seed: candidate sampling, D_pre, and the torch init seed."""
    sampling, pretraining, init = np.random.SeedSequence(seed).spawn(3)
    return (np.random.default_rng(sampling), np.random.default_rng(pretraining), int(init.generate_state(1)[0]))


def _pretrained_planner(
    bounds: tuple[np.ndarray, np.ndarray],
    target: np.ndarray,
    config: PathSearchConfig,
    torch_seed: int,
    pretrain_rng: np.random.Generator,
) -> QPlanner:
    """Q as the search has it before its first hop: made with the run's settings, pre-trained on D_pre."""
    planner = QPlanner(
        bounds,
        target,
        lambda_t=config.lambda_t,
        lambda_d=config.lambda_d,
        c_t=config.c_t,
        scale=np.asarray(config.scale),
        hidden=config.hidden,
        lr_finetune=config.lr_finetune,
        finetune_steps=config.finetune_steps,
        seed=torch_seed,
    )
    planner.pretrain(
        config.pretrain_samples, config.pretrain_epochs, config.lr_pretrain, pretrain_rng, config.pretrain_batch
    )
    return planner


def rebuild_q(
    delta_target: np.ndarray,
    bounds: tuple[np.ndarray, np.ndarray],
    config: PathSearchConfig,
    seed: int,
    observed: Sequence[tuple[np.ndarray, float]],
) -> QPlanner:
    """Q exactly as :func:`path_search` had it after the attempts `observed`, in order.

    `observed` holds each attempt's (Δs, L_task) as its HopLog records them (`delta`, `loss`);
    the search's bounds, config and seed rebuild the pre-trained Q (the same seed streams), and
    each attempt is one fine-tune on D, as the search does after every hop. So a result bag's
    hops give back the Q its run ended with (``ros_difftransfer.experiments.landscape``)."""
    target = as_delta(delta_target, "Δs_target")
    _, pretrain_rng, torch_seed = _seed_streams(seed)
    planner = _pretrained_planner(check_bounds(bounds), target, config, torch_seed, pretrain_rng)
    for x, loss in observed:
        planner.observe(as_delta(x, "an observed Δs"), float(loss) / (config.loss_scale or 1.0))
    return planner


def _ranked(
    candidates: list[np.ndarray], estimates: np.ndarray, target: np.ndarray, scale: np.ndarray, config: PathSearchConfig
) -> list[int]:
    """The candidates' indices in the order the search tries them: the target first (with
    `target_first`), else the lowest Q estimate; then the rest by estimate (stable)."""
    first = int(np.argmin(estimates))
    if config.target_first:
        at_target = [i for i, c in enumerate(candidates) if scaled_norm(c - target, scale) <= config.eps_pose]
        first = at_target[0] if at_target else first
    return [first, *(int(i) for i in np.argsort(estimates, kind="stable") if i != first)]


def path_search(
    delta_source: np.ndarray,
    delta_target: np.ndarray,
    actions_source: np.ndarray,
    hop_fn: HopFn,
    bounds: tuple[np.ndarray, np.ndarray],
    config: PathSearchConfig = PathSearchConfig(),
    seed: int = 0,
    on_hop: Callable[[HopLog], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    method: str = METHOD_DIFF_TRANSFER,
    hops_fn: HopsFn | None = None,
) -> RunResult:
    """Q-guided path search from Δs_source to Δs_target (Algorithm 2), with an explicit stack.

    With `config.parallel_candidates` = k > 1 each step tries the k best-ranked candidates of the
    current sub-task in one `hops_fn` call (None: one `hop_fn` call each) and continues from
    the best-ranked success; a success ranked below it is logged as not accepted and goes back
    on its sub-task's candidates, so backtracking can try it again.

    Ends when a hop at Δs_target (within eps_pose) succeeds, or with success False when the
    budget of gradient iterations is spent, the source's candidates are exhausted, a path reaches
    max_depth, or `should_stop()` returns True. `on_hop` sees every attempt's HopLog.
    """
    start = time.perf_counter()
    source, target, actions_source = check_search_inputs(delta_source, delta_target, actions_source)
    low, high = check_bounds(bounds)
    for name, point in (("Δs_source", source), ("Δs_target", target)):
        if np.any(point < low) or np.any(point > high):
            raise ValueError(
                f"{name}={point.tolist()} lies outside the task-space bounds "
                f"low={low.tolist()}, high={high.tolist()}; widen the bounds or move it"
            )
    scale = np.asarray(config.scale)
    sample_rng, pretrain_rng, torch_seed = _seed_streams(seed)

    record = SearchRecord(method, seed, target, config, actions_source, [source], on_hop, start)
    best_depth = 0

    if scaled_norm(source - target, scale) <= config.eps_pose:
        return record.result(True, REASON_REACHED)
    if should_stop is not None and should_stop():
        return record.result(False, REASON_STOPPED)

    planner = _pretrained_planner((low, high), target, config, torch_seed, pretrain_rng)

    def new_frame(delta: np.ndarray, actions: np.ndarray, depth: int, path: list[np.ndarray]) -> _Frame:
        candidates = list(
            sample_candidates(delta, config.n_candidates, config.eps_sample, scale, (low, high), sample_rng)
        )
        if scaled_norm(delta - target, scale) <= config.eps_sample:
            candidates[-1] = target.copy()
        return _Frame(delta, actions, depth, path, candidates)

    stack = [new_frame(source, actions_source, 0, [source])]
    while True:
        if should_stop is not None and should_stop():
            return record.result(False, REASON_STOPPED)
        budget_left = config.budget - record.iterations
        if budget_left <= 0:
            return record.result(False, REASON_BUDGET)
        frame = stack[-1]
        if not frame.candidates:
            stack.pop()
            record.backtracks += 1
            if not stack:
                return record.result(False, REASON_EXHAUSTED)
            continue
        estimates = planner.estimate(np.array(frame.candidates))
        width = min(config.parallel_candidates, len(frame.candidates), budget_left)
        order = _ranked(frame.candidates, estimates, target, scale, config)[:width]
        picked = [frame.candidates[i] for i in order]
        q_values = [float(estimates[i]) for i in order]
        for i in sorted(order, reverse=True):
            frame.candidates.pop(i)
        max_iterations = min(config.n_epoch, budget_left // width)
        batch = [StepRequest(frame.actions.copy(), frame.delta.copy(), x.copy(), max_iterations) for x in picked]
        if width > 1 and hops_fn is not None:
            outcomes = list(hops_fn(batch))
        else:
            outcomes = [hop_fn(step) for step in batch]
        kept: tuple[np.ndarray, np.ndarray, HopLog] | None = None
        for x, q_value, outcome in zip(picked, q_values, outcomes, strict=True):
            iterations, loss, success, actions = record.count(outcome, x, max_iterations)
            planner.observe(x, loss / (config.loss_scale or 1.0))
            log = record.log(x, iterations, loss, outcome.distance, success and kept is None, q_value, frame.depth + 1)
            if log.accepted:
                kept = (x, actions, log)
            elif success:
                frame.candidates.append(x)  # reached, but a better-ranked one was kept: back on the sub-task
        if kept is None:
            continue
        x, actions, log = kept
        child_path = [*frame.path, x]
        at_target = scaled_norm(x - target, scale) <= config.eps_pose
        if at_target or frame.depth + 1 > best_depth:
            best_depth = frame.depth + 1
            record.reach(actions, child_path, log.hop_index)
        if at_target:
            return record.result(True, REASON_REACHED)
        if frame.depth + 1 >= config.max_depth:
            return record.result(False, REASON_MAX_DEPTH)
        stack.append(new_frame(x, actions, frame.depth + 1, child_path))
