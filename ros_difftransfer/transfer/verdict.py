"""A run's verdict: its C-engine replay at Δs_target, and the benchmark's own judge where the task has one."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ros_difftransfer.engine.controller import limit_report, within_limits
from ros_difftransfer.engine.judge import judge
from ros_difftransfer.engine.replay import Replay
from ros_difftransfer.engine.scene import scene_facts
from ros_difftransfer.search.result import Cost, RunResult
from ros_difftransfer.tasks import Task


def judged(res: RunResult, spec: Task, target: np.ndarray, rep: Replay, distance_mjx: float, cost: Cost) -> RunResult:
    """`res` as the run's answer: successful only if its C replay `rep` at Δs_target is, with that
    replay's d, the port's own d (`distance_mjx`), what it simulated, the benchmark's verdict and
    how near the robot's limits its actions and the replayed arm come. Its actions are those the
    controller runs, as `rep` ran them (the limit filter's, which leaves a method's own as they
    are): a motion past a limit is no success, whatever the replay says."""
    actions = rep.actions
    limits = limit_report(spec, actions, robot_qvel=rep.robot_qvel)
    kept = within_limits(limits)
    return dataclasses.replace(
        res,
        task=spec.name,
        actions=actions,
        success=bool(res.success and rep.success and kept),
        reason=res.reason if kept else f"{res.reason}; past the robot's joint limits",
        distance=rep.distance,
        distance_mjx=distance_mjx,
        distance_unit=spec.unit,
        replay=rep,
        cost=cost,
        rollouts=cost.rollouts,
        limits=limits,
        **benchmark_verdict(spec, actions, target),
    )


def benchmark_verdict(task: Task, actions: np.ndarray, delta: np.ndarray) -> dict[str, Any]:
    """The RunResult fields of the benchmark's own judgement of `actions` at Δs (none for a task
    without a benchmark): a replay in its unmodified model, judged by its rule (`judge.judge`), as
    a user's `judge` of the result's actions gives it again."""
    if task.benchmark is None:
        return {}
    verdict = judge(task, actions, delta, scene_facts(task).control_dt)
    return {"benchmark": verdict.element, "benchmark_success": verdict.success, "benchmark_distance": verdict.distance}
