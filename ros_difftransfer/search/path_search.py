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

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.search.q_network import QPlanner
from ros_difftransfer.search.result import HopLog, RunResult
from ros_difftransfer.search.task_space import as_delta, check_bounds, scaled_norm
from ros_difftransfer.tasks import Task

METHOD_DIFF_TRANSFER = "diff-transfer"
METHOD_LAMBDA0 = "diff-transfer-lambda0"
METHOD_LINEAR = "linear-interpolation"

REASON_REACHED = "reached target"
REASON_BUDGET = "budget exhausted"
REASON_EXHAUSTED = "candidates exhausted"
REASON_STOPPED = "stopped"
REASON_MAX_DEPTH = "max depth reached"
REASON_HOP_FAILED = "hop failed"


class HopOutcome(Protocol):
    """What one transfer step returns (transfer_step.TransferResult satisfies it)."""

    @property
    def loss(self) -> float:
        """L_task after optimisation."""

    @property
    def success(self) -> bool:
        """Whether L_task reached eps_t, judged by replay."""

    @property
    def actions(self) -> np.ndarray:
        """(T, m) optimised actions."""

    @property
    def iterations(self) -> int:
        """Gradient iterations used."""

    @property
    def distance(self) -> float:
        """The paper's d, in the task's unit."""

    @property
    def rollouts(self) -> int:
        """Simulated rollouts used."""


@dataclass(frozen=True)
class Hop:
    """One transfer step's arguments (what a HopFn takes), for a batch of them."""

    actions: np.ndarray
    delta_start: np.ndarray
    delta_next: np.ndarray
    max_iterations: int
    eps_t: float | None = None


#: Several transfer steps run as one batch: their outcomes, in order.
HopsFn = Callable[[Sequence[Hop]], list[HopOutcome]]


class HopFn(Protocol):
    """One transfer step: adapt `actions`, which solve the sub-task `delta_start`, to `delta_next`.

    At most `max_iterations` gradient iterations (min(n_epoch, budget left)); `eps_t` overrides
    the run's ε_t (the target's refinement). `delta_start` labels the actions it starts from, so
    a step that runs elsewhere (the transfer node) is told where they came from."""

    def __call__(
        self,
        actions: np.ndarray,
        delta_start: np.ndarray,
        delta_next: np.ndarray,
        max_iterations: int,
        eps_t: float | None = None,
    ) -> HopOutcome: ...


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


def check_outcome(outcome: HopOutcome, delta: np.ndarray, max_iterations: int) -> tuple[int, float, bool, np.ndarray]:
    """Validated (iterations, loss, success, actions) of one hop, or a ValueError naming the hop."""
    iterations = int(outcome.iterations)
    if not 0 <= iterations <= max_iterations:
        raise ValueError(
            f"hop_fn used {iterations} iterations for Δs={delta.tolist()} but was allowed "
            f"max_iterations={max_iterations}; the transfer step must stop at max_iterations"
        )
    loss = float(outcome.loss)
    if not math.isfinite(loss):
        raise ValueError(
            f"hop_fn returned a non-finite loss ({loss}) for Δs={delta.tolist()}; the transfer "
            f"step must report a finite L_task (e.g. the last finite one) so Q can learn from it"
        )
    actions = np.array(outcome.actions, dtype=float)
    if actions.ndim != 2:
        raise ValueError(f"hop_fn returned actions of shape {actions.shape} for Δs={delta.tolist()}; expected (T, m)")
    return iterations, loss, bool(outcome.success), actions


def _check_inputs(
    delta_source: np.ndarray, delta_target: np.ndarray, actions_source: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Source, target and source actions as validated float arrays."""
    source = as_delta(delta_source, "Δs_source")
    target = as_delta(delta_target, "Δs_target")
    actions = np.array(actions_source, dtype=float)
    if actions.ndim != 2:
        raise ValueError(f"actions_source must be a (T, m) array, got shape {actions.shape}")
    return source, target, actions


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
    source, target, actions_source = _check_inputs(delta_source, delta_target, actions_source)
    low, high = check_bounds(bounds)
    for name, point in (("Δs_source", source), ("Δs_target", target)):
        if np.any(point < low) or np.any(point > high):
            raise ValueError(
                f"{name}={point.tolist()} lies outside the task-space bounds "
                f"low={low.tolist()}, high={high.tolist()}; widen the bounds or move it"
            )
    scale = np.asarray(config.scale)
    sample_rng, pretrain_rng, torch_seed = _seed_streams(seed)

    hops: list[HopLog] = []
    n_iter = rollouts = backtracks = 0
    best = _Frame(source, actions_source, 0, [source])
    best_hop: int | None = None

    def result(success: bool, reason: str) -> RunResult:
        return RunResult.of_hops(
            method=method,
            seed=seed,
            delta_target=target,
            success=success,
            reason=reason,
            actions=best.actions,
            path=best.path,
            hops=hops,
            rollouts=rollouts,
            wall_s=time.perf_counter() - start,
            config=config.to_dict(),
            backtracks=backtracks,
            final_hop=best_hop,
        )

    if scaled_norm(source - target, scale) <= config.eps_pose:
        return result(True, REASON_REACHED)
    if should_stop is not None and should_stop():
        return result(False, REASON_STOPPED)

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
            return result(False, REASON_STOPPED)
        budget_left = config.budget - n_iter
        if budget_left <= 0:
            return result(False, REASON_BUDGET)
        frame = stack[-1]
        if not frame.candidates:
            stack.pop()
            backtracks += 1
            if not stack:
                return result(False, REASON_EXHAUSTED)
            continue
        estimates = planner.estimate(np.array(frame.candidates))
        width = min(config.parallel_candidates, len(frame.candidates), budget_left)
        order = _ranked(frame.candidates, estimates, target, scale, config)[:width]
        picked = [frame.candidates[i] for i in order]
        q_values = [float(estimates[i]) for i in order]
        for i in sorted(order, reverse=True):
            frame.candidates.pop(i)
        max_iterations = min(config.n_epoch, budget_left // width)
        if width == 1:
            outcomes = [hop_fn(frame.actions.copy(), frame.delta.copy(), picked[0].copy(), max_iterations)]
        else:
            batch = [Hop(frame.actions.copy(), frame.delta.copy(), x.copy(), max_iterations) for x in picked]
            outcomes = (
                list(hops_fn(batch))
                if hops_fn is not None
                else [hop_fn(h.actions, h.delta_start, h.delta_next, h.max_iterations) for h in batch]
            )
        kept: tuple[np.ndarray, np.ndarray, HopLog] | None = None
        for x, q_value, outcome in zip(picked, q_values, outcomes, strict=True):
            iterations, loss, success, actions = check_outcome(outcome, x, max_iterations)
            n_iter += iterations
            rollouts += int(outcome.rollouts)
            planner.observe(x, loss / (config.loss_scale or 1.0))
            keep = success and kept is None
            log = HopLog(
                hop_index=len(hops),
                delta=x,
                iterations=iterations,
                loss=loss,
                distance=float(outcome.distance),
                accepted=keep,
                q_value=q_value,
                depth=frame.depth + 1,
            )
            hops.append(log)
            if on_hop is not None:
                on_hop(log)
            if keep:
                kept = (x, actions, log)
            elif success:
                frame.candidates.append(x)  # reached, but a better-ranked one was kept: back on the sub-task
        if kept is None:
            continue
        x, actions, log = kept
        child_path = [*frame.path, x]
        at_target = scaled_norm(x - target, scale) <= config.eps_pose
        if at_target or frame.depth + 1 > best.depth:
            best = _Frame(x, actions, frame.depth + 1, child_path)
            best_hop = log.hop_index
        if at_target:
            return result(True, REASON_REACHED)
        if frame.depth + 1 >= config.max_depth:
            return result(False, REASON_MAX_DEPTH)
        stack.append(new_frame(x, actions, frame.depth + 1, child_path))


def linear_interpolation(
    delta_source: np.ndarray,
    delta_target: np.ndarray,
    actions_source: np.ndarray,
    hop_fn: HopFn,
    config: PathSearchConfig = PathSearchConfig(),
    seed: int = 0,
    on_hop: Callable[[HopLog], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> RunResult:
    """The Linear Interpolation ablation: evenly spaced waypoints on the straight line, no Q.

    Spacing is the largest even step <= eps_sample in the scaled norm; one hop per waypoint,
    each warm-started from the previous one. A failed hop ends the run ("hop failed"). The
    search is deterministic; `seed` is only recorded.
    """
    start = time.perf_counter()
    source, target, actions = _check_inputs(delta_source, delta_target, actions_source)
    scale = np.asarray(config.scale)
    total = float(scaled_norm(target - source, scale))
    waypoints: list[np.ndarray] = []
    if total > config.eps_pose:
        n_hops = math.ceil(total / config.eps_sample)
        if n_hops > 1 and total / (n_hops - 1) <= config.eps_sample:
            n_hops -= 1
        waypoints = [source + (target - source) * (i / n_hops) for i in range(1, n_hops)] + [target.copy()]

    hops: list[HopLog] = []
    path = [source]
    n_iter = rollouts = 0
    final_hop: int | None = None

    def result(success: bool, reason: str) -> RunResult:
        return RunResult.of_hops(
            method=METHOD_LINEAR,
            seed=seed,
            delta_target=target,
            success=success,
            reason=reason,
            actions=actions,
            path=path,
            hops=hops,
            rollouts=rollouts,
            wall_s=time.perf_counter() - start,
            config=config.to_dict(),
            final_hop=final_hop,
        )

    for depth, x in enumerate(waypoints, start=1):
        if should_stop is not None and should_stop():
            return result(False, REASON_STOPPED)
        budget_left = config.budget - n_iter
        if budget_left <= 0:
            return result(False, REASON_BUDGET)
        max_iterations = min(config.n_epoch, budget_left)
        outcome = hop_fn(actions.copy(), path[-1].copy(), x.copy(), max_iterations)
        iterations, loss, success, hop_actions = check_outcome(outcome, x, max_iterations)
        n_iter += iterations
        rollouts += int(outcome.rollouts)
        log = HopLog(
            hop_index=len(hops),
            delta=x,
            iterations=iterations,
            loss=loss,
            distance=float(outcome.distance),
            accepted=success,
            q_value=math.nan,
            depth=depth,
        )
        hops.append(log)
        if on_hop is not None:
            on_hop(log)
        if not success:
            return result(False, REASON_HOP_FAILED)
        actions, final_hop = hop_actions, log.hop_index
        path.append(x)
    return result(True, REASON_REACHED)
