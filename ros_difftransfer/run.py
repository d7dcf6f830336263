"""One transfer run: validate, dispatch to a registered method, refine, judge by a C-engine
replay, record as a bag.

The methods live in :mod:`ros_difftransfer.methods` (one module each, one signature); every
one reaches the simulator through a solver port (:mod:`ros_difftransfer.solver`): this
process's MJX functions by default, the ROS nodes' services in the planner node. A gradient
method that has reached the target at ε_t is refined there toward ε_final (`refine_target`).
Success and d come from replaying the final actions in the C engine.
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
from ros_difftransfer.methods import DEFAULT_METHOD, Problem, get_method
from ros_difftransfer.methods.diff_transfer import sampling_of
from ros_difftransfer.path_search import PathSearchConfig, check_outcome
from ros_difftransfer.result import HopLog, RunResult
from ros_difftransfer.scene_markers import replay_scene
from ros_difftransfer.solver import LocalSolver, SolverPort
from ros_difftransfer.tasks import BAGS_DIR, Task, get_task, validate_delta
from ros_difftransfer.transfer_step import Sampling, default_eps_final, default_eps_t
from ros_difftransfer.verify import replay

RESULTS_DIR = BAGS_DIR / "results"


def resolve_config(task: Task, config: PathSearchConfig | None) -> PathSearchConfig:
    """The run's hyper-parameters: defaults, the task's ε_t, ε_final and learning rate when unset,
    and L_task's scale in the reward (an untouched object costs 1)."""
    cfg = config or PathSearchConfig()
    if cfg.eps_t <= 0:
        cfg = dataclasses.replace(cfg, eps_t=default_eps_t(task))
    if cfg.eps_final <= 0:
        cfg = dataclasses.replace(cfg, eps_final=default_eps_final(task))
    if cfg.learning_rate <= 0:
        cfg = dataclasses.replace(cfg, learning_rate=task.learning_rate)
    if cfg.loss_scale <= 0:
        cfg = dataclasses.replace(cfg, loss_scale=(task.goal - task.initial) ** 2)
    return cfg


def local_port(task: Task, cfg: PathSearchConfig, should_stop: Callable[[], bool] | None = None) -> LocalSolver:
    """The solver port in this process, with the run's learning rate, ε_t and knots."""
    return LocalSolver(task.name, learning_rate=cfg.learning_rate, eps_t=cfg.eps_t, knots=cfg.knots,
                       should_stop=should_stop)


def refine_target(res: RunResult, target: np.ndarray, port: SolverPort, cfg: PathSearchConfig,
                  on_hop: Callable[[HopLog], None] | None = None, sampling: Sampling | None = None) -> RunResult:
    """A reached target, refined by one more transfer step there toward ε_final.

    Every hop stops at ε_t, the target's too, so a run would end anywhere within ε_t of the
    goal. The step starts from the reached actions and keeps the best it evaluates, so it never
    ends worse; its iterations count in N and it is logged as a last hop to Δs_target (q_value
    NaN). No-op on failure, with ε_final ≥ ε_t, or without budget left. Its outcome is checked
    as a search hop's is (`check_outcome`). `sampling`: refine with the sampling transfer step."""
    allowed = min(cfg.n_epoch, cfg.budget - res.iterations)
    if not res.success or cfg.eps_final >= cfg.eps_t or allowed < 1:
        return res
    out = port.transfer_step(res.actions, res.final_delta, target, allowed, cfg.eps_final, sampling=sampling)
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
    method: str = DEFAULT_METHOD,
    seed: int = 0,
    config: PathSearchConfig | None = None,
    source_bag: str | Path | None = None,
    port: SolverPort | None = None,
    on_hop: Callable[[HopLog], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    out_dir: str | Path | None = None,
    write_bag: bool = True,
    bag_tag: str = "",
) -> RunResult:
    """Transfer the task's source actions to Δs_target with the registered `method`.

    `port` is the solver port (default: this process's MJX functions; the planner node's port is
    the nodes, so it compiles nothing). The result's `cost` is what the method and its
    refinement simulated; `distance_mjx` is the port's own rollout of the final actions. `bag_tag`
    goes into the bag's name (run_transfer_many: the target's index)."""
    t0 = time.perf_counter()
    spec = get_task(task)
    chosen = get_method(method)
    target = validate_delta(spec, delta_target)
    cfg = resolve_config(spec, config)
    source = load_source(spec, source_bag)
    port = port or local_port(spec, cfg, should_stop)
    start = port.cost.copy()
    problem = Problem(task=spec, source=source, target=target, port=port, config=cfg, seed=seed, on_hop=on_hop,
                      should_stop=should_stop)
    res = chosen.run(problem)
    if chosen.refine:
        sampling = sampling_of(problem, len(res.hops)) if chosen.sampling_hops else None
        res = refine_target(res, target, port, cfg, on_hop, sampling)
    cost = port.cost.since(start)
    rep = replay(spec, res.actions, target)
    _, q_final = port.rollout_batch(np.asarray(res.actions, float)[None], target[None])
    result = dataclasses.replace(res, task=spec.name, method=method, success=bool(res.success and rep.success),
                                 distance=rep.distance, distance_mjx=spec.distance(float(q_final[0])),
                                 distance_unit=spec.unit, wall_s=time.perf_counter() - t0, replay=rep, cost=cost,
                                 rollouts=cost.rollouts)
    if write_bag:
        result.bag = save_result_bag(result, source, out_dir, bag_tag)
    return result


def save_result_bag(result: RunResult, source: ActionRecord, out_dir: str | Path | None = None,
                    tag: str = "") -> Path:
    """The run as a rosbag2 MCAP bag: source and final actions, path, progress, summary, joint states, and
    the final replay as markers and TF (scene_markers) for ROS viewers."""
    spec = get_task(result.task)
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S%f")
    name = "_".join(filter(None, (result.task, result.method, f"s{result.seed}", tag, stamp)))
    path = Path(out_dir or RESULTS_DIR) / name
    path.parent.mkdir(parents=True, exist_ok=True)
    actions = action_record(spec, result.actions, result.delta_target)
    frames = joint_state_frames(result.replay, actions.control_dt, spec.object_joint) if result.replay else []
    shapes, scene = replay_scene(spec, result.replay, result.delta_target) if result.replay else ([], [])
    return write_result_bag(path, actions=actions, source=source, hops=result.hops, summary=result.summary(),
                            joint_states=frames, method=result.method, delta_target=result.delta_target,
                            scene_shapes=shapes, scene_frames=scene)
