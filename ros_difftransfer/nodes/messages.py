"""The project's ROS messages to and from the library's records, with no engine behind them: status
codes, float arrays, stamps, a run's hops, summary and path, an action sequence's record. A
client of the nodes needs these and nothing heavier."""

from __future__ import annotations

import array
import importlib
import time
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from difftransfer_interfaces.msg import ActionSequence, PathHop, TransferPath, TransferSummary

from ros_difftransfer.bags import ActionRecord, HopRecord, SummaryRecord
from ros_difftransfer.bags.records import message_fields, record_from_fields

# Status codes, identical in every response of the interface package (checked in the tests).
STATUS_OK = 0
STATUS_FAILED = 1
STATUS_INVALID = 2
STATUS_BUSY = 3
STATUS_CANCELED = 4
STATUS_NAMES = {
    STATUS_OK: "OK",
    STATUS_FAILED: "FAILED",
    STATUS_INVALID: "INVALID",
    STATUS_BUSY: "BUSY",
    STATUS_CANCELED: "CANCELED",
}

#: What a hop's answer counts, each of the type its messages carry: a TransferStep response, a
#: HopResult message, the library's step result and the planner's view of a hop all hold these.
HOP_COUNTS: dict[str, type] = {
    "success": bool,
    "loss": float,
    "distance": float,
    "iterations": int,
    "nonfinite_gradients": int,
    "gradient_evals": int,
    "rollouts": int,
    "batched_calls": int,
}


def hop_counts(result: Any) -> dict[str, Any]:
    """The :data:`HOP_COUNTS` fields of a hop's result or answer, each cast to its type."""
    return {name: kind(getattr(result, name)) for name, kind in HOP_COUNTS.items()}


def f64(x: Any) -> array.array:
    """A ``float64[]`` field value from anything array-like (C-contiguous float64 bytes)."""
    return array.array("d", np.ascontiguousarray(np.asarray(x, dtype=np.float64)).reshape(-1).tobytes())


def from_f64(field: Any) -> np.ndarray:
    """A ``float64[]`` field as a float64 numpy array (a view when the field is a buffer)."""
    if isinstance(field, array.array) and field.typecode == "d":
        return np.frombuffer(field, dtype=np.float64) if len(field) else np.zeros(0)
    return np.asarray(field, dtype=np.float64).reshape(-1)


def interface_class(type_name: str) -> Any:
    """The Python class of a ROS 2 interface type ``pkg/msg/Name`` (or ``srv``, ``action``).

    ValueError when the name is not of that form, ImportError naming the type when its Python
    class is not installed in this environment."""
    parts = type_name.split("/")
    if len(parts) != 3 or parts[1] not in ("msg", "srv", "action") or not all(parts):
        raise ValueError(f"{type_name!r} is not a ROS 2 interface type 'pkg/msg/Name'")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])
    except (ImportError, AttributeError) as exc:
        raise ImportError(f"the Python class of {type_name} is not installed in this environment ({exc})") from None


def stamp_msg(t_ns: int | None = None) -> Any:
    """A builtin_interfaces/Time for ``t_ns`` (default: the wall clock now)."""

    t_ns = time.time_ns() if t_ns is None else int(t_ns)
    sec, nsec = divmod(t_ns, 1_000_000_000)
    return Time(sec=int(sec), nanosec=int(nsec))


def record_to_msg(record: ActionRecord, stamp: Any = None) -> Any:
    """An ActionSequence message holding ``record`` (actuator targets flattened row-major)."""

    msg = ActionSequence()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.task = record.task
    msg.scene_file = record.scene_file
    msg.scene_sha256 = record.scene_sha256
    msg.delta = f64(record.delta)
    msg.control_dt = float(record.control_dt)
    msg.joint_names = list(record.joint_names)
    msg.steps = int(record.steps)
    msg.actuator_targets = f64(record.actuator_targets)
    msg.initial_qpos = f64(record.initial_qpos)
    msg.initial_qvel = f64(record.initial_qvel)
    return msg


def msg_to_record(msg: Any) -> ActionRecord:
    """The ActionRecord of an ActionSequence message; ValueError when it is malformed."""
    m = len(msg.joint_names)
    values = from_f64(msg.actuator_targets)
    steps = int(msg.steps)
    if m == 0 or steps == 0 or values.size != steps * m:
        raise ValueError(
            f"ActionSequence has steps={steps}, {m} joint names and {values.size} actuator "
            f"targets; expected steps x joints = {steps * m} values"
        )
    return ActionRecord(
        task=msg.task,
        scene_file=msg.scene_file,
        scene_sha256=msg.scene_sha256,
        delta=from_f64(msg.delta),
        control_dt=msg.control_dt,
        joint_names=list(msg.joint_names),
        actuator_targets=values.reshape(steps, m),
        initial_qpos=from_f64(msg.initial_qpos),
        initial_qvel=from_f64(msg.initial_qvel),
    )


def _fields_msg(msg_cls: Any, record: HopRecord | SummaryRecord) -> Any:
    """A message of ``msg_cls`` holding a record's fields (arrays as ``float64[]``)."""
    return msg_cls(
        **{
            name: f64(value) if isinstance(value, np.ndarray) else value
            for name, value in message_fields(record).items()
        }
    )


def hop_to_msg(hop: HopRecord) -> Any:
    """A PathHop message of a hop (a bags.HopRecord, or its subclass result.HopLog)."""

    return _fields_msg(PathHop, hop)


def hop_from_msg(msg: Any) -> HopRecord:
    """The HopRecord of a PathHop message."""
    return record_from_fields(HopRecord, msg)


def summary_to_msg(summary: SummaryRecord, stamp: Any = None) -> Any:
    """A TransferSummary message of a run's summary record (as its bag holds it)."""

    msg = _fields_msg(TransferSummary, summary)
    if stamp is not None:
        msg.header.stamp = stamp
    return msg


def summary_from_msg(msg: Any) -> SummaryRecord:
    """The SummaryRecord of a TransferSummary message."""
    return record_from_fields(SummaryRecord, msg)


def path_msg(task: str, method: str, delta_target: Sequence[float], hops: Iterable[Any], stamp: Any = None) -> Any:
    """A TransferPath message: every attempt of one run, in order."""

    msg = TransferPath(task=task, method=method, delta_target=f64(delta_target), hops=[hop_to_msg(h) for h in hops])
    if stamp is not None:
        msg.header.stamp = stamp
    return msg
