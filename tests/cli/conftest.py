"""What the command-line tests share: a stand-in for run_transfer, so that a command's parsing,
progress and output are tested without running a transfer."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import pytest


class FakeRun:
    """Stands in for run_transfer: records each call's task and task point, reports two hops of
    3 iterations through on_hop, and answers JSON as a run does (the shape's values on a shape task)."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, list[float]]] = []

    def __call__(self, task: Any, delta: Any, *, on_hop: Any = None, **_kwargs: Any) -> SimpleNamespace:
        from ros_difftransfer.bags import HopRecord

        point = [float(v) for v in delta]
        self.calls.append((task.name, point))
        for i in range(2 if on_hop is not None else 0):
            hop = HopRecord(hop_index=i, delta=delta, iterations=3, loss=0.1, distance=0.5, accepted=True, q_value=0.0)
            on_hop(hop)
        out = {"task": task.name, "method": "diff-transfer", "seed": 0, "delta_target": point, "success": True}
        out |= {"reason": "reached target", "distance": 0.5, "distance_unit": task.unit, "iterations": 6}
        out |= {"subtasks": 2, "path": [], "wall_s": 0.1, "bag": "none"}
        if task.shape:
            out["shape"] = dict(zip(task.shape_names, point[6:], strict=True))
        return SimpleNamespace(to_json=lambda: out)


@pytest.fixture()
def fake_run(monkeypatch: pytest.MonkeyPatch) -> FakeRun:
    """run_transfer replaced by a FakeRun for the test."""
    import ros_difftransfer.transfer.run

    fake = FakeRun()
    monkeypatch.setattr(ros_difftransfer.transfer.run, "run_transfer", fake)
    return fake
