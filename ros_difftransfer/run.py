"""One transfer run: pick a method, run it, judge it by a C-engine replay, record it as a bag.

Methods (the paper's Diff-Transfer, its baseline and its two ablations), all on the same
transfer_step:
- diff-transfer: Q-network guided path search (Algorithm 2);
- direct: one transfer_step from A_source straight to Δs_target, with the whole budget;
- linear: evenly spaced straight path of sub-tasks, no Q-network;
- lambda0: diff-transfer with λ_t = 0 in the reward.
Each, once it has reached the target at ε_t, refines it there toward ε_final (`refine_target`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from ros_difftransfer.bags import ActionRecord, write_result_bag
from ros_difftransfer.demos import action_record, joint_state_frames, load_source
from ros_difftransfer.path_search import HopFn, PathSearchConfig, check_outcome, linear_interpolation, path_search
from ros_difftransfer.result import HopLog, RunResult
from ros_difftransfer.scene_markers import replay_scene
from ros_difftransfer.sim import get_simulator
from ros_difftransfer.tasks import BAGS_DIR, Task, get_task, validate_delta
from ros_difftransfer.transfer_step import TransferResult, default_eps_final, default_eps_t, transfer_step
from ros_difftransfer.verify import replay

METHODS: tuple[str, ...] = ("diff-transfer", "direct", "linear", "lambda0")
RESULTS_DIR = BAGS_DIR / "results"


def resolve_config(task: Task, config: PathSearchConfig | None, method: str) -> PathSearchConfig:
    """The run's hyper-parameters: defaults, the task's ε_t and learning rate when unset, L_task's scale in the
    reward (an untouched object costs 1), λ_t = 0 for lambda0."""
    cfg = config or PathSearchConfig()
    if cfg.eps_t <= 0:
        cfg = dataclasses.replace(cfg, eps_t=default_eps_t(task))
    if cfg.eps_final <= 0:
        cfg = dataclasses.replace(cfg, eps_final=default_eps_final(task))
    if cfg.learning_rate <= 0:
        cfg = dataclasses.replace(cfg, learning_rate=task.learning_rate)
    if cfg.loss_scale <= 0:
        cfg = dataclasses.replace(cfg, loss_scale=(task.goal - task.initial) ** 2)
    if method == "lambda0":
        cfg = dataclasses.replace(cfg, lambda_t=0.0)
    return cfg


def subtask_bounds(task: Task, source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The task space the sub-tasks are sampled in: the task's bounds, with each coordinate in
    which the target equals the source held there (zero width). A pose change in x, y and yaw
    (RLBench's variations) is searched in those three, not in z, roll and pitch as well."""
    low, high = task.bounds
    fixed = np.isclose(source, target, atol=1e-9)
    return np.where(fixed, target, low), np.where(fixed, target, high)


def local_hop_fn(task: Task, cfg: PathSearchConfig, should_stop: Callable[[], bool] | None = None) -> HopFn:
    """transferStep in this process, with the run's learning rate and ε_t (or the given `eps_t`).

    The step itself needs only the actions, so `delta_start` (their label) is not used here."""
    sim = get_simulator(task.name)

    def hop(actions: np.ndarray, delta_start: np.ndarray, delta_next: np.ndarray, max_iterations: int,
            eps_t: float | None = None) -> TransferResult:
        return transfer_step(sim, actions, delta_next, n_epoch=max_iterations, learning_rate=cfg.learning_rate,
                             eps_t=cfg.eps_t if eps_t is None else eps_t, knots=cfg.knots, should_stop=should_stop)

    return hop


def direct(source: np.ndarray, target: np.ndarray, actions_source: np.ndarray, hop_fn: HopFn,
           cfg: PathSearchConfig, seed: int, on_hop: Callable[[HopLog], None] | None = None) -> RunResult:
    """Direct Transfer: one transfer step from A_source (solving Δs `source`) straight to the target,
    with the whole budget."""
    t0 = time.perf_counter()
    out = hop_fn(actions_source, source, target, cfg.budget)
    hop = HopLog(hop_index=0, delta=target, iterations=out.iterations, loss=out.loss, distance=out.distance,
                 accepted=bool(out.success), q_value=float("nan"), depth=1)
    if on_hop:
        on_hop(hop)
    return RunResult.of_hops(method="direct", seed=seed, delta_target=target, success=bool(out.success),
                             reason="reached target" if out.success else out.reason, actions=out.actions,
                             path=[source, target] if out.success else [source], hops=[hop], rollouts=out.rollouts,
                             wall_s=time.perf_counter() - t0, config=cfg.to_dict(), final_hop=0 if out.success else None)


def refine_target(res: RunResult, target: np.ndarray, hop_fn: HopFn, cfg: PathSearchConfig,
                  on_hop: Callable[[HopLog], None] | None = None) -> RunResult:
    """A reached target, refined by one more transfer step there toward ε_final.

    Every hop stops at ε_t, the target's too, so a run would end anywhere within ε_t of the
    goal. The step starts from the reached actions and keeps the best it evaluates, so it never
    ends worse; its iterations count in N and it is logged as a last hop to Δs_target (q_value
    NaN). No-op on failure, with ε_final ≥ ε_t, or without budget left. Its outcome is checked
    as a search hop's is (`check_outcome`)."""
    allowed = min(cfg.n_epoch, cfg.budget - res.iterations)
    if not res.success or cfg.eps_final >= cfg.eps_t or allowed < 1:
        return res
    out = hop_fn(res.actions, res.final_delta, target, allowed, cfg.eps_final)
    iterations, loss, _, actions = check_outcome(out, target, allowed)
    log = HopLog(hop_index=len(res.hops), delta=target, iterations=iterations, loss=loss,
                 distance=out.distance, accepted=True, q_value=float("nan"),
                 depth=res.hops[-1].depth if res.hops else 0)
    if on_hop:
        on_hop(log)
    return dataclasses.replace(res, actions=actions, hops=[*res.hops, log],
                               iterations=res.iterations + iterations, rollouts=res.rollouts + out.rollouts)


def run_transfer(
    task: str,
    delta_target: Any,
    *,
    method: str = "diff-transfer",
    seed: int = 0,
    config: PathSearchConfig | None = None,
    source_bag: str | Path | None = None,
    hop_fn: HopFn | None = None,
    on_hop: Callable[[HopLog], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    out_dir: str | Path | None = None,
    write_bag: bool = True,
    mjx_distance: Callable[[np.ndarray, np.ndarray], float] | None = None,
) -> RunResult:
    """Transfer the task's source actions to Δs_target with `method`; see the module docstring.

    `mjx_distance(actions, Δs)` gives the optimiser's own d of the final actions (default: this
    process's MJX rollout; the planner node asks the sim node instead, so it compiles nothing)."""
    t0 = time.perf_counter()
    spec = get_task(task)
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}: choose one of {', '.join(METHODS)}")
    target = validate_delta(spec, delta_target)
    cfg = resolve_config(spec, config, method)
    source = load_source(spec, source_bag)
    hop = hop_fn or local_hop_fn(spec, cfg, should_stop)
    a0 = source.actuator_targets
    if method == "direct":
        res = direct(source.delta, target, a0, hop, cfg, seed, on_hop)
    elif method == "linear":
        res = linear_interpolation(source.delta, target, a0, hop, cfg, seed=seed, on_hop=on_hop, should_stop=should_stop)
    else:
        res = path_search(source.delta, target, a0, hop, bounds=subtask_bounds(spec, source.delta, target), config=cfg, seed=seed,
                          on_hop=on_hop, should_stop=should_stop, method=method)
    res = refine_target(res, target, hop, cfg, on_hop)
    rep = replay(spec, res.actions, target)
    if mjx_distance is None:
        mjx_d = spec.distance(get_simulator(spec.name).rollout(res.actions, target).object_joint[-1])
    else:
        mjx_d = float(mjx_distance(res.actions, target))
    result = dataclasses.replace(res, task=spec.name, method=method, success=bool(res.success and rep.success),
                                 distance=rep.distance, distance_mjx=mjx_d, distance_unit=spec.unit,
                                 wall_s=time.perf_counter() - t0, replay=rep)
    if write_bag:
        result.bag = save_result_bag(result, source, out_dir)
    return result


def save_result_bag(result: RunResult, source: ActionRecord, out_dir: str | Path | None = None) -> Path:
    """The run as a rosbag2 MCAP bag: source and final actions, path, progress, summary, joint states, and
    the final replay as markers and TF (scene_markers) for ROS viewers."""
    spec = get_task(result.task)
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S%f")
    path = Path(out_dir or RESULTS_DIR) / f"{result.task}_{result.method}_s{result.seed}_{stamp}"
    path.parent.mkdir(parents=True, exist_ok=True)
    actions = action_record(spec, result.actions, result.delta_target)
    frames = joint_state_frames(result.replay, actions.control_dt, spec.object_joint) if result.replay else []
    shapes, scene = replay_scene(spec, result.replay, result.delta_target) if result.replay else ([], [])
    return write_result_bag(path, actions=actions, source=source, hops=result.hops, summary=result.summary(),
                            joint_states=frames, method=result.method, delta_target=result.delta_target,
                            scene_shapes=shapes, scene_frames=scene)
