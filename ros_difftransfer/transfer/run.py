"""One transfer run: validate, dispatch to a registered method, refine, judge by a C-engine
replay, record as a bag.

The methods live in :mod:`ros_difftransfer.methods` (one module each, one signature); every
one reaches the simulator through a solver port (:mod:`ros_difftransfer.search.solver`): this
process's MJX functions by default, the ROS nodes' services in the planner node. A gradient
method that has reached the target at ε_t is refined there toward ε_final (`refine_target`).
Success and d come from replaying the final actions in the C engine. Where a stochastic
method's MJX success fails that replay (the engines disagree on a contact), the run re-plans
from the start with another seed, up to `PathSearchConfig.replans` times within the budget
left, every attempt counted in N and the cost: a user's engine is the C one, so an answer that
only MJX accepts is not an answer.

Given a library of solved transfers (:mod:`ros_difftransfer.transfer.library`), a run starts from the
entry, of those nearer to its target than the source (the path search's scaled norm), whose
actions leave the lowest L_task at the target (one batched rollout of the nearest few), and a
successful run is added to it; the result's `library` says which start it used.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import time
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from ros_difftransfer.bags import ActionRecord, write_result_bag
from ros_difftransfer.engine.demos import action_record, joint_state_frames, load_source
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.engine.scene_markers import replay_scene
from ros_difftransfer.methods import DEFAULT_METHOD, Problem, get_method
from ros_difftransfer.methods.diff_transfer import sampling_of
from ros_difftransfer.search.config import PathSearchConfig
from ros_difftransfer.search.hops import StepRequest, check_outcome
from ros_difftransfer.search.local_solver import LocalSolver
from ros_difftransfer.search.result import HopLog, RunResult
from ros_difftransfer.search.solver import SolverPort
from ros_difftransfer.search.task_space import point_scale
from ros_difftransfer.sim.sampling_settings import Sampling
from ros_difftransfer.sim.simulator import get_simulator
from ros_difftransfer.sim.transfer_step import default_eps_final, default_eps_t
from ros_difftransfer.tasks import BAGS_DIR, Task, validate_delta
from ros_difftransfer.tasks.limits import joint_trajectory
from ros_difftransfer.transfer.checkpoint import Checkpoint, Tracker
from ros_difftransfer.transfer.library_start import LibraryRun
from ros_difftransfer.transfer.verdict import judged

RESULTS_DIR = BAGS_DIR / "results"
_log = logging.getLogger(__name__)


def resolve_config(task: Task, config: PathSearchConfig | None) -> PathSearchConfig:
    """The run's hyper-parameters: defaults, the task's ε_t, ε_final and learning rate when unset,
    the task's budget where the run keeps the default one, L_task's scale in the reward (an
    untouched object costs 1), and for a shape task the scale of each shape parameter after Δs's."""
    cfg = config or PathSearchConfig()
    if task.shape:
        cfg = dataclasses.replace(cfg, scale=point_scale(cfg.scale, [p.scale for p in task.shape]))
    if task.budget and cfg.budget == PathSearchConfig.budget:
        cfg = dataclasses.replace(cfg, budget=task.budget)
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
    return LocalSolver(
        get_simulator(task), learning_rate=cfg.learning_rate, eps_t=cfg.eps_t, knots=cfg.knots, should_stop=should_stop
    )


def replan_seed(seed: int, replan: int) -> int:
    """The seed of a run's `replan`-th re-plan: its own stream, the same on every machine."""
    return int(np.random.SeedSequence([seed, 1_000_003, replan]).generate_state(1)[0] & 0x7FFFFFFF)


def refine_target(
    res: RunResult,
    target: np.ndarray,
    port: SolverPort,
    cfg: PathSearchConfig,
    on_hop: Callable[[HopLog], None] | None = None,
    sampling: Sampling | None = None,
) -> RunResult:
    """A reached target, refined by one more transfer step there toward ε_final (`on_hop` sees it).

    Every hop stops at ε_t, the target's too, so a run would end anywhere within ε_t of the
    goal. The step starts from the reached actions and keeps the best it evaluates, so it never
    ends worse; its iterations count in N and it is logged as a last hop to Δs_target (q_value
    NaN). No-op on failure, with ε_final ≥ ε_t, without budget left, or when the hop that reached
    the target is already within ε_final. Its outcome is checked as a search hop's is
    (`check_outcome`). `sampling`: refine with the sampling transfer step."""
    allowed = min(cfg.n_epoch, cfg.budget - res.iterations)
    reached = res.hops[res.final_hop].loss if res.final_hop is not None and res.final_hop < len(res.hops) else math.inf
    if not res.success or cfg.eps_final >= cfg.eps_t or allowed < 1 or reached <= cfg.eps_final:
        return res
    out = port.transfer_step(StepRequest(res.actions, res.final_delta, target, allowed, cfg.eps_final, sampling))
    iterations, loss, _, actions = check_outcome(out, target, allowed)
    log = HopLog(
        hop_index=len(res.hops),
        delta=target,
        iterations=iterations,
        loss=loss,
        distance=out.distance,
        accepted=True,
        q_value=float("nan"),
        depth=res.hops[-1].depth if res.hops else 0,
    )
    if on_hop:
        on_hop(log)
    return dataclasses.replace(
        res,
        actions=actions,
        hops=[*res.hops, log],
        iterations=res.iterations + iterations,
        rollouts=res.rollouts + out.rollouts,
    )


def run_transfer(
    task: Task,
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
    resume: Checkpoint | None = None,
    checkpoint: Callable[[Checkpoint], None] | None = None,
    bag_tag: str = "",
    joint_names: list[str] | None = None,
    library: str | Path | None = None,
) -> RunResult:
    """Transfer the task's source actions to Δs_target with the registered `method`.

    `port` is the solver port (default: this process's MJX functions; the planner node's port is
    the nodes, so it compiles nothing). The result's `cost` is what the method and its
    refinement simulated; `distance_mjx` is the port's own rollout of the final actions.
    `checkpoint(Checkpoint)` is called after every accepted attempt; a run given `resume` goes on
    from that checkpoint's sub-task, its attempts, N, cost and wall time counted in (`resumed` says
    how many attempts it carried over). `bag_tag` goes into the bag's name (run_transfer_many: the
    target's index); `joint_names` are the robot's names of the actuated joints in the bag's
    JointTrajectory (default: the task's, `Task.robot_joint_names`).

    `library`: a library file of solved transfers (None: none; the CLI and the planner node pass
    the user's, ``library.default_path``). Unless resumed or the method starts only from its
    source (`Method.from_library`), the run starts from the entry nearest to Δs_target when that
    is nearer than the source's Δs in the path search's scaled norm (when its actions already leave
    L_task within ε_final there and the C replay agrees, they are the answer, after the one
    screening call); a successful run is added.
    The result's `library` records the start used ("source" or the entry's id, with its Δs and
    distance) and the entry added; a library that cannot be used is reported in one warning line
    and the run goes on from the source."""
    t0 = time.perf_counter()
    spec = task
    chosen = get_method(method)
    target = validate_delta(spec, delta_target)
    cfg = resolve_config(spec, config)
    source = load_source(spec, source_bag)
    if spec.shape:  # the source is on the source shape: σ = 0
        source = dataclasses.replace(source, delta=validate_delta(spec, source.delta))
    port = port or local_port(spec, cfg, should_stop)
    with contextlib.closing(LibraryRun(library, spec)) as shelf:
        start = shelf.start(source, target, cfg, resume, chosen.from_library, port)
        result = shelf.answer(spec, method, seed, target, cfg, start, on_hop)
        if result is None:
            result = _solve(
                spec, chosen, method, target, cfg, source, start, seed, port, on_hop, should_stop, checkpoint
            )
            if shelf.record.get("screened", 0) > 1:  # the screening batch: one simulator call, in N as every batch
                result = dataclasses.replace(result, iterations=result.iterations + 1)
        shelf.add(result, source, source_bag)
        result.library = dict(shelf.record)
    result.wall_s = time.perf_counter() - t0 + (resume.wall_s if resume is not None else 0.0)
    result.shape = {p.name: float(v) for p, v in zip(spec.shape, target[6:], strict=True)}
    if write_bag:
        result.bag = save_result_bag(result, spec, source, out_dir, bag_tag, joint_names)
    return result


def _solve(
    spec: Task,
    chosen: Any,
    method: str,
    target: np.ndarray,
    cfg: PathSearchConfig,
    source: ActionRecord,
    start: Checkpoint,
    seed: int,
    port: SolverPort,
    on_hop: Callable[[HopLog], None] | None,
    should_stop: Callable[[], bool] | None,
    checkpoint: Callable[[Checkpoint], None] | None,
) -> RunResult:
    """run_transfer's search from `start`, its re-plans and its judgement by the C replay."""
    tracker = Tracker(port, start, on_hop, checkpoint)
    begin = dataclasses.replace(source, delta=start.delta, actuator_targets=start.actions)
    problem = Problem(
        task=spec,
        source=begin,
        target=target,
        port=tracker,
        config=cfg,
        seed=seed,
        on_hop=tracker.hop,
        should_stop=should_stop,
    )
    replans = 0
    while True:
        offset = len(tracker.hops)
        res = chosen.run(problem)
        if chosen.refine:
            sampling = sampling_of(problem, len(tracker.hops)) if chosen.sampling_hops else None
            res = refine_target(res, target, tracker, problem.config, tracker.hop, sampling)
        rep = replay(spec, res.actions, target)
        used = sum(h.iterations for h in tracker.hops)
        if (
            not res.success
            or rep.success
            or not chosen.stochastic
            or replans >= cfg.replans
            or used >= cfg.budget
            or problem.stopped
        ):
            break
        replans += 1
        problem = dataclasses.replace(
            problem, seed=replan_seed(seed, replans), config=dataclasses.replace(cfg, budget=cfg.budget - used)
        )
    cost = start.cost.plus(tracker.port.cost.since(tracker.cost_start))
    hops = tracker.hops
    reason = res.reason + (
        f" after {replans} re-plan{'s' * (replans > 1)} (an MJX success failed its C-engine replay)" if replans else ""
    )
    res = dataclasses.replace(
        res,
        hops=hops,
        path=[*start.path[:-1], *res.path],
        reason=reason,
        iterations=sum(h.iterations for h in hops),
        rejected=sum(not h.accepted for h in hops),
        subtasks=sum(h.accepted for h in hops),
        resumed=len(start.hops),
        final_hop=None if res.final_hop is None else res.final_hop + offset,
    )
    _, q_final = tracker.port.rollout_batch(np.asarray(res.actions, float)[None], target[None])
    return judged(
        dataclasses.replace(res, method=method, seed=seed), spec, target, rep, spec.distance(float(q_final[0])), cost
    )


def save_result_bag(
    result: RunResult,
    spec: Task,
    source: ActionRecord,
    out_dir: str | Path | None = None,
    tag: str = "",
    joint_names: list[str] | None = None,
) -> Path:
    """The run as a rosbag2 MCAP bag: source and final actions (also as a JointTrajectory with the
    motion's velocities and accelerations, under the robot's `joint_names`, default the task's),
    path, progress, summary, joint states, and the final replay as markers and TF (scene_markers) for ROS viewers."""
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S%f")
    name = "_".join(filter(None, (result.task, result.method, f"s{result.seed}", tag, stamp)))
    path = Path(out_dir or RESULTS_DIR) / name
    path.parent.mkdir(parents=True, exist_ok=True)
    actions = action_record(spec, result.actions, result.delta_target)
    frames = joint_state_frames(spec, result.replay, actions.control_dt) if result.replay else []
    shapes, scene = replay_scene(spec, result.replay, result.delta_target) if result.replay else ([], [])
    return write_result_bag(
        path,
        actions=actions,
        source=source,
        hops=result.hops,
        summary=result.summary(),
        joint_states=frames,
        method=result.method,
        delta_target=result.delta_target,
        scene_shapes=shapes,
        scene_frames=scene,
        trajectory=joint_trajectory(actions, joint_names or spec.robot_joint_names),
    )
