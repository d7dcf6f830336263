"""A run's verdict: its C-engine replay at Δs_target, and the benchmark's own judge where the task has one."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ros_difftransfer.engine.controller import limit_report
from ros_difftransfer.engine.judge import judge
from ros_difftransfer.engine.replay import Replay
from ros_difftransfer.engine.scene import scene_facts
from ros_difftransfer.search.result import Cost, RunResult
from ros_difftransfer.tasks import Task


def judged(res: RunResult, spec: Task, target: np.ndarray, rep: Replay, distance_mjx: float, cost: Cost) -> RunResult:
    """`res` as the run's answer: successful only if its C replay `rep` at Δs_target is, with that
    replay's d, the port's own d (`distance_mjx`), what it simulated, the benchmark's verdict and
    how near the robot's limits its actions and the replayed arm come."""
    return dataclasses.replace(
        res,
        task=spec.name,
        success=bool(res.success and rep.success),
        distance=rep.distance,
        distance_mjx=distance_mjx,
        distance_unit=spec.unit,
        replay=rep,
        cost=cost,
        rollouts=cost.rollouts,
        limits=limit_report(spec, res.actions, robot_qvel=rep.robot_qvel),
        **benchmark_verdict(spec, res.actions, target),
    )


def benchmark_verdict(task: Task, actions: np.ndarray, delta: np.ndarray) -> dict[str, Any]:
    """The RunResult fields of the benchmark's own judgement of `actions` at Δs (none for a task
    without a benchmark): a replay in its unmodified model, judged by its rule (`judge.judge`)."""
    if task.benchmark is None:
        return {}
    verdict = judge(task, actions, delta, scene_facts(task).control_dt)
    return {"benchmark": verdict.element, "benchmark_success": verdict.success, "benchmark_distance": verdict.distance}
