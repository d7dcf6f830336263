"""Shared by the render, plot and marker tests: a short result bag of a real task."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ros_difftransfer.bags import HopRecord, SummaryRecord, write_result_bag
from ros_difftransfer.engine.demos import action_record, load_source
from ros_difftransfer.tasks import get_task

#: Long enough (0.4 s) for the Panda's limit filter to let the base joint turn by 0.4 rad and stop.
STEPS = 40


def short_result_bag(path: Path, task_name: str = "close_grill", steps: int = STEPS) -> Path:
    """A result bag whose replays are `steps` control steps long: the source actions, and "final"
    actions that turn the arm's base joint by 0.4 rad, at the task's hard target; three hops."""
    task = get_task(task_name)
    source = load_source(task)
    target = np.array(task.hard_target)
    a = source.actuator_targets[:steps].copy()
    final = a.copy()
    final[:, 0] += np.linspace(0.0, 0.4, steps)
    src = action_record(task, a, source.delta)
    hops = [
        HopRecord(
            hop_index=i,
            delta=target * (i + 1) / 3,
            iterations=2 + i,
            loss=0.5 / (i + 1),
            distance=1.0,
            accepted=i != 1,
            q_value=0.1,
        )
        for i in range(3)
    ]
    summary = SummaryRecord(
        task=task.name,
        method="diff-transfer",
        seed=0,
        delta_target=target,
        success=True,
        iterations=9,
        subtasks=2,
        rejected=1,
        rollouts=12,
        distance=0.5,
        distance_mjx=0.5,
        distance_unit=task.unit,
        wall_s=1.0,
        reason="reached target",
        params_yaml="{}\n",
    )
    return write_result_bag(
        path, actions=action_record(task, final, target), source=src, hops=hops, summary=summary, method="diff-transfer"
    )
