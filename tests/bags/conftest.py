"""The result bag that most bag tests read: every topic of a run, written once per test."""

from __future__ import annotations

from pathlib import Path

import pytest
from bag_support import START, make_actions, make_hops, make_joints, make_summary

from ros_difftransfer import bags


@pytest.fixture()
def result_bag(tmp_path: Path) -> dict:
    src, act = make_actions(1), make_actions(2, steps=7)
    hops, summary, joints = make_hops(), make_summary(), make_joints()
    path = bags.write_result_bag(
        tmp_path / "run",
        actions=act,
        source=src,
        hops=hops,
        summary=summary,
        joint_states=joints,
        method="diff_transfer",
        start_ns=START,
    )
    return {"path": path, "actions": act, "source": src, "hops": hops, "summary": summary, "joints": joints}
