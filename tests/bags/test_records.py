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
    assert list(message_fields(deep)) == ["hop_index", "delta", "iterations", "loss", "distance", "accepted",
                                          "q_value"]
    assert record_from_fields(HopRecord, type("PathHop", (), message_fields(deep))) == hop
    summary = make_summary()
    assert record_from_fields(SummaryRecord, type("TransferSummary", (), message_fields(summary))) == summary
