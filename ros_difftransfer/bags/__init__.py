"""The storage layer: rosbag2 bags (MCAP storage, metadata.yaml version 9); imports nothing else of the project.

The project's one place that writes and reads bags, pure Python on top of ``rosbags``
(rosbag2 layout, CDR serialization, RIHS01 type hashes) and ``mcap`` (recovery of truncated
files); it never imports rclpy, so the library core can produce and inspect bags on machines
without ROS. One module a job:

- :mod:`.records`: the record types, topics and message type names (what the core uses);
- :mod:`.cdr`: the typestore and CDR encoding of records;
- :mod:`.writer`: :class:`RawBagWriter`; :mod:`.run_bags`: the bags of a run and of a demonstration;
- :mod:`.reader`: :class:`BagReader` (tolerant of killed writers; :mod:`.sources`) and the ``read_*`` functions;
- :mod:`.info`: ``bag info``;
- :mod:`.reindex`: ``bag reindex``, a bag whose writer died made whole again.
"""

from ros_difftransfer.bags.cdr import MSG_DIR, decode_record, encode_record, typestore
from ros_difftransfer.bags.errors import BagError, BagNotFoundError, BagTruncatedWarning
from ros_difftransfer.bags.info import bag_info, format_bag_info
from ros_difftransfer.bags.reader import (
    BagReader,
    iter_raw_messages,
    read_actions,
    read_hops,
    read_joint_states,
    read_joint_trajectory,
    read_summary,
    topic_qos,
)
from ros_difftransfer.bags.records import (
    TOPIC_ACTIONS,
    TOPIC_JOINT_STATES,
    TOPIC_JOINT_TRAJECTORY,
    TOPIC_PATH,
    TOPIC_PROGRESS,
    TOPIC_SCENE_MARKERS,
    TOPIC_SOURCE_ACTIONS,
    TOPIC_SUMMARY,
    TOPIC_TF,
    TYPE_ACTION_SEQUENCE,
    TYPE_JOINT_STATE,
    TYPE_JOINT_TRAJECTORY,
    TYPE_MARKER_ARRAY,
    TYPE_PATH_HOP,
    TYPE_TF_MESSAGE,
    TYPE_TRANSFER_PATH,
    TYPE_TRANSFER_SUMMARY,
    ActionRecord,
    HopRecord,
    JointStateFrame,
    SceneFrame,
    SceneShape,
    SummaryRecord,
    TrajectoryRecord,
)
from ros_difftransfer.bags.reindex import ReindexResult, reindex
from ros_difftransfer.bags.run_bags import write_demo_bag, write_result_bag
from ros_difftransfer.bags.writer import RawBagWriter, make_qos

__all__ = [
    "MSG_DIR",
    "TOPIC_ACTIONS",
    "TOPIC_JOINT_STATES",
    "TOPIC_JOINT_TRAJECTORY",
    "TOPIC_PATH",
    "TOPIC_PROGRESS",
    "TOPIC_SCENE_MARKERS",
    "TOPIC_SOURCE_ACTIONS",
    "TOPIC_SUMMARY",
    "TOPIC_TF",
    "TYPE_ACTION_SEQUENCE",
    "TYPE_JOINT_STATE",
    "TYPE_JOINT_TRAJECTORY",
    "TYPE_MARKER_ARRAY",
    "TYPE_PATH_HOP",
    "TYPE_TF_MESSAGE",
    "TYPE_TRANSFER_PATH",
    "TYPE_TRANSFER_SUMMARY",
    "ActionRecord",
    "BagError",
    "BagNotFoundError",
    "BagReader",
    "BagTruncatedWarning",
    "HopRecord",
    "JointStateFrame",
    "RawBagWriter",
    "SceneFrame",
    "SceneShape",
    "ReindexResult",
    "SummaryRecord",
    "TrajectoryRecord",
    "bag_info",
    "decode_record",
    "encode_record",
    "format_bag_info",
    "iter_raw_messages",
    "make_qos",
    "read_actions",
    "read_hops",
    "read_joint_trajectory",
    "read_joint_states",
    "read_summary",
    "reindex",
    "topic_qos",
    "typestore",
    "write_demo_bag",
    "write_result_bag",
]
