"""Tests of ros_difftransfer.bags.records: the record types validate what they hold."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from bag_support import make_actions, make_hops, make_summary

from ros_difftransfer.bags.records import (
    ActionRecord,
    HopRecord,
    JointStateFrame,
    SummaryRecord,
    message_fields,
    record_from_fields,
)


def test_record_validation() -> None:
    good = make_actions()
    with pytest.raises(ValueError, match="actuator_targets"):
        ActionRecord(**{**vars(good), "actuator_targets": np.zeros((4, 2))})
    with pytest.raises(ValueError, match="delta"):
        ActionRecord(**{**vars(good), "delta": np.zeros(5)})
    with pytest.raises(ValueError, match="initial_qpos"):
        ActionRecord(**{**vars(good), "initial_qpos": np.zeros(2)})
    with pytest.raises(ValueError, match="velocity"):
        JointStateFrame(t=0.0, names=["a", "b"], position=[1, 2], velocity=[1])


@dataclass(eq=False)
class DeepHop(HopRecord):
    """A hop with a field its message does not have (as path_search's hop log has its depth)."""

    depth: int = 0


def test_hop_and_summary_fields_are_their_messages_fields() -> None:
    hop = make_hops(1)[0]
    deep = DeepHop(**vars(hop), depth=3)
    assert list(message_fields(deep)) == ["hop_index", "delta", "iterations", "loss", "distance", "accepted", "q_value"]
    assert record_from_fields(HopRecord, type("PathHop", (), message_fields(deep))) == hop
    summary = make_summary()
    assert record_from_fields(SummaryRecord, type("TransferSummary", (), message_fields(summary))) == summary


def test_an_action_records_message_fields_hold_its_targets_flat() -> None:
    actions = make_actions()
    flat = message_fields(actions)
    assert flat["steps"] == actions.steps and flat["actuator_targets"].shape == (actions.actuator_targets.size,)
    assert record_from_fields(ActionRecord, type("ActionSequence", (), flat)) == actions
    with pytest.raises(ValueError, match="actuator_targets holds"):
        record_from_fields(ActionRecord, type("ActionSequence", (), {**flat, "steps": actions.steps + 1}))


def test_scene_shapes_and_frames_are_checked_when_made() -> None:
    from ros_difftransfer.bags import SceneFrame, SceneShape

    shape = dict(
        frame_id="link",
        ns="robot",
        id=0,
        shape=2,
        position=[0, 0, 0],
        orientation=[0, 0, 0, 1],
        scale=[1, 1, 1],
        color=[1, 0, 0, 1],
    )
    assert SceneShape(**shape) == SceneShape(**shape)
    with pytest.raises(ValueError, match="CUBE, SPHERE or CYLINDER"):
        SceneShape(**{**shape, "shape": 10})
    with pytest.raises(ValueError, match=r"orientation \(x, y, z, w\)"):
        SceneShape(**{**shape, "orientation": [1, 0, 0]})
    with pytest.raises(ValueError, match="2 parents for 1 children"):
        SceneFrame(
            t=0.0, parents=["world", "a"], children=["a"], translations=np.zeros((1, 3)), rotations=np.zeros((1, 4))
        )
    with pytest.raises(ValueError, match=">= 0 seconds"):
        SceneFrame(t=-1.0, parents=[], children=[], translations=np.zeros((0, 3)), rotations=np.zeros((0, 4)))
