"""Tests of ros_difftransfer.bags.info: what `bag info` reports, from the storage itself."""

from __future__ import annotations

from pathlib import Path

import pytest
from bag_support import write_foreign_bag

from ros_difftransfer import bags


def test_info_of_a_bag_written_by_rosbags(tmp_path: Path) -> None:
    path = tmp_path / "foreign"
    stamps, _ = write_foreign_bag(path)
    info = bags.bag_info(path)
    assert info["message_count"] == 5
    assert info["topics"] == [
        {"name": "/robot/joint_states", "type": "sensor_msgs/msg/JointState", "count": 5, "serialization_format": "cdr"}
    ]
    assert info["start_ns"] == stamps[0] and info["end_ns"] == stamps[-1]
    assert info["duration_s"] == pytest.approx(0.2)
    assert info["storage"] == "mcap" and info["version"] == 9 and info["complete"] is True
    assert info["problems"] == []
    text = bags.format_bag_info(info)
    assert "Messages:          5" in text
    assert "Topic: /robot/joint_states | Type: sensor_msgs/msg/JointState | Count: 5" in text
    assert "Duration:          0.200000000s" in text


def test_info_of_a_result_bag_lists_its_files_and_distro(result_bag: dict) -> None:
    info = bags.bag_info(result_bag["path"])
    assert [f["path"] for f in info["files"]] == ["run_0.mcap"]
    assert info["size_bytes"] == (result_bag["path"] / "run_0.mcap").stat().st_size
    assert info["ros_distro"] == "jazzy" and info["custom_data"]["ros_difftransfer.kind"] == "result"
    assert "ROS Distro:        jazzy" in bags.format_bag_info(info)
