"""Tests of ros_difftransfer.bags.cdr: records to CDR and back, and type hashes as rosidl makes them."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from bag_support import START, make_actions, make_hops, make_joints, make_summary

from ros_difftransfer import bags
from ros_difftransfer.bags import HopRecord, cdr
from ros_difftransfer.bags.records import TYPE_TRANSFER_SUMMARY, message_fields


def test_encode_decode_every_record() -> None:
    records = [make_actions(), make_hops(1)[0], make_summary(), make_joints(1)[0]]
    types = [bags.TYPE_ACTION_SEQUENCE, bags.TYPE_PATH_HOP, bags.TYPE_TRANSFER_SUMMARY, bags.TYPE_JOINT_STATE]
    for record, want_type in zip(records, types, strict=True):
        msgtype, raw = bags.encode_record(record, stamp_ns=START)
        assert msgtype == want_type
        assert bags.decode_record(msgtype, raw) == record


def test_a_field_out_of_range_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="out of range"):
        bags.encode_record(HopRecord(-1, np.zeros(6), 1, 0, 0, True, 0))  # uint32 hop_index


def test_rihs01_matches_rosidl(result_bag: dict, tmp_path: Path) -> None:
    """The type hashes in the bag equal what rosidl computes from the same .msg files."""
    adapter = pytest.importorskip("rosidl_adapter.msg")
    typedesc = pytest.importorskip("rosidl_generator_type_description")
    share = Path(sys.prefix) / "share"
    if not (share / "std_msgs" / "msg" / "Header.json").exists():
        pytest.skip("std_msgs type descriptions are not installed in this environment")
    pkg_dir = bags.MSG_DIR.parent
    idl_root = tmp_path / "idl"
    (idl_root / "msg").mkdir(parents=True)
    tuples = []
    for msg in sorted(bags.MSG_DIR.glob("*.msg")):
        adapter.convert_msg_to_idl(pkg_dir, "difftransfer_interfaces", msg.relative_to(pkg_dir), idl_root / "msg")
        tuples.append(f"{idl_root}:msg/{msg.stem}.idl")
    args = tmp_path / "args.json"
    args.write_text(
        json.dumps(
            {
                "package_name": "difftransfer_interfaces",
                "output_dir": str(tmp_path / "json"),
                "idl_tuples": tuples,
                "include_paths": [
                    f"std_msgs:{share / 'std_msgs'}",
                    f"builtin_interfaces:{share / 'builtin_interfaces'}",
                ],
            }
        )
    )
    rosidl = {}
    for out in typedesc.generate_type_hash(str(args)):
        top = json.loads(Path(out).read_text())["type_hashes"][0]
        rosidl[top["type_name"]] = top["hash_string"]
    assert len(rosidl) == len(list(bags.MSG_DIR.glob("*.msg")))
    meta = yaml.safe_load((result_bag["path"] / "metadata.yaml").read_text())
    in_bag = {
        t["topic_metadata"]["type"]: t["topic_metadata"]["type_description_hash"]
        for t in meta["rosbag2_bagfile_information"]["topics_with_message_count"]
    }
    for msgtype, rihs in rosidl.items():
        assert bags.typestore().hash_rihs01(msgtype) == rihs
        if msgtype in in_bag:
            assert in_bag[msgtype] == rihs


@pytest.mark.parametrize("older", list(cdr.LEGACY_SUMMARIES))
def test_a_summary_recorded_before_its_newer_fields_is_read_with_their_defaults(older: str) -> None:
    """A bag recorded before the limit fields (and, older still, the benchmark fields) reads back with
    those fields at their defaults and every other field as it was."""
    summary = make_summary()
    store = cdr.typestore()
    kept = {k: v for k, v in message_fields(summary).items() if k in store.types[older].__dataclass_fields__}
    header = store.types["std_msgs/msg/Header"](
        stamp=store.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=""
    )
    raw = store.serialize_cdr(store.types[older](header=header, **kept), older)
    back = cdr.decode_record(TYPE_TRANSFER_SUMMARY, bytes(raw))
    assert back.limit_names == [] and back.limit_ratios.size == 0
    assert (back.task, back.iterations, back.reason, back.wall_s) == (
        summary.task,
        summary.iterations,
        summary.reason,
        summary.wall_s,
    )
