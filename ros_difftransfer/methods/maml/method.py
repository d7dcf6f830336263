"""The MAML method: fine-tune the task's meta-trained policy on Δs_target (training it first where
no checkpoint holds it), and return its noise-free actions."""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ros_difftransfer.bags.records import ActionRecord
from ros_difftransfer.methods.maml.checkpoint import Checkpoint, checkpoint_path
from ros_difftransfer.methods.maml.config import MAMLConfig
from ros_difftransfer.methods.maml.policy import policy_actions
from ros_difftransfer.methods.maml.train import finetune, meta_train
from ros_difftransfer.methods.registry import Problem
from ros_difftransfer.search.result import RunResult
from ros_difftransfer.search.solver import SolverPort
from ros_difftransfer.sim.knots import KnotSpace
from ros_difftransfer.tasks import Task


def load_or_train(
    task: Task,
    source: ActionRecord,
    port: SolverPort,
    *,
    directory: str | Path | None = None,
    config: MAMLConfig | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> tuple[Checkpoint, Path, bool]:
    """The task's checkpoint (loaded, checked against the task and source) and whether this call
    trained it: absent, it is meta-trained with `config` (default MAMLConfig()) and saved."""
    path = checkpoint_path(task.name, directory)
    if path.exists():
        ckpt = Checkpoint.load(path)
        ckpt.check_fits(task, source, path)
        print(
            f"maml: loaded the meta-trained policy of {task.name} from {path} ({ckpt.epochs} epochs"
            f"{', ' + ckpt.stopped if ckpt.stopped else ''})",
            file=sys.stderr,
            flush=True,
        )
        return ckpt, path, False
    config = config or MAMLConfig()
    print(
        f"maml: no checkpoint at {path}: meta-training {task.name} for {config.epochs} epochs first "
        f"(`difftransfer maml-train --task {task.name}` makes one ahead of the runs)",
        file=sys.stderr,
        flush=True,
    )
    ckpt = meta_train(task, source, port, config, save_to=path, should_stop=should_stop)
    return ckpt, path, True


def run(problem: Problem) -> RunResult:
    """Fine-tune the task's meta-trained policy on Δs_target; its noise-free actions are the result."""
    t0 = time.perf_counter()
    task, source, target, port = problem.task, problem.source, problem.target, problem.port
    ckpt, path, trained = load_or_train(task, source, port, should_stop=problem.should_stop)
    config = ckpt.config
    space = KnotSpace.around(source.actuator_targets, config.knots, port.ctrl_low, port.ctrl_high, task.robot.scale)
    net = ckpt.policy(port.m)
    scale = float((task.goal - task.initial) ** 2) or 1.0
    rng = np.random.default_rng(np.random.SeedSequence([problem.seed, 2]))
    epochs = min(config.finetune_epochs, problem.config.budget)
    curve = finetune(net, space, target, port, config, epochs, scale, rng, problem.should_stop)
    actions = policy_actions(net, space)
    losses, q_final = port.rollout_batch(actions[None], np.asarray(target, float)[None])
    reached = task.succeeded(float(q_final[0]))
    hop = problem.attempt(len(curve), float(losses[0]), task.distance(float(q_final[0])), reached)
    reason = "reached target" if reached else ("stopped" if problem.stopped else "fine-tuning missed the goal")
    run_config = {
        **problem.config.to_dict(),
        "maml": {
            **config.to_dict(),
            "checkpoint": str(path),
            "trained_in_this_run": trained,
            "meta_epochs": ckpt.epochs,
            "source_deltas": ckpt.source_deltas.tolist(),
            "finetune_loss": curve,
        },
    }
    res = problem.straight_result("maml", [hop], actions, reason, 0, t0, run_config)
    return dataclasses.replace(res, iterations_offline=ckpt.iterations_offline)
