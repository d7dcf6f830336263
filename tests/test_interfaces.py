"""The built difftransfer_interfaces package: imports, type support, CDR round trip, constants.

Needs rclpy and the interface package installed into the venv (`make interfaces`); the
whole module is skipped, with the reason, when either cannot be imported. Nothing here
starts DDS (serialization and type support need no node).
"""

from __future__ import annotations

import array
import importlib
import re
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

try:
    import rclpy.serialization
    import rclpy.type_support
except ImportError as exc:  # pragma: no cover - depends on the environment
    pytest.skip(f"rclpy cannot be imported ({exc}); run `make venv`", allow_module_level=True)

try:
    import difftransfer_interfaces.action  # noqa: F401
    import difftransfer_interfaces.msg  # noqa: F401
    import difftransfer_interfaces.srv  # noqa: F401
except ImportError as exc:  # pragma: no cover - depends on the environment
    pytest.skip(
        f"difftransfer_interfaces cannot be imported ({exc}); run `make interfaces`",
        allow_module_level=True,
    )

SRC = Path(__file__).resolve().parents[1] / "msgs_schemas" / "difftransfer_interfaces"

MESSAGES = ["ActionSequence", "HopRequest", "HopResult", "PathHop", "TransferPath", "TransferSummary"]
SERVICES = ["Rollout", "RolloutBatch", "RolloutGrad", "TransferStep", "TransferSteps", "TransferToDelta"]
ACTIONS = ["Transfer", "TransferMany"]

_CONSTANT = re.compile(r"^\s*\S+\s+([A-Z][A-Z0-9_]*)\s*=\s*(\S+)\s*$")
_FIELD = re.compile(r"^\s*\S+\s+([a-z][a-z0-9_]*)(\s+\S.*)?$")


def _sections(path: Path) -> list[tuple[list[str], dict[str, str]]]:
    """(field names in order, {constant: value text}) of each `---` section of a .msg/.srv/.action."""
    sections: list[tuple[list[str], dict[str, str]]] = [([], {})]
    for raw in path.read_text().splitlines():
        line = raw.split("#", 1)[0].rstrip()
        if not line.strip():
            continue
        if line.strip() == "---":
            sections.append(([], {}))
            continue
        fields, constants = sections[-1]
        m = _CONSTANT.match(line)
        if m:
            constants[m.group(1)] = m.group(2)
            continue
        m = _FIELD.match(line)
        assert m, f"{path.name}: cannot parse line {raw!r}"
        fields.append(m.group(1))
    return sections


def _constants(cls) -> dict[str, int]:
    return {n: getattr(cls, n) for n in dir(cls) if re.fullmatch(r"STATUS_[A-Z0-9_]+", n)}


def _message_classes(kind: str, name: str) -> list[tuple[str, type]]:
    mod = importlib.import_module(f"difftransfer_interfaces.{kind}")
    cls = getattr(mod, name)
    if kind == "msg":
        return [("", cls)]
    if kind == "srv":
        return [("Request", cls.Request), ("Response", cls.Response)]
    return [("Goal", cls.Goal), ("Result", cls.Result), ("Feedback", cls.Feedback)]


ALL = [("msg", n) for n in MESSAGES] + [("srv", n) for n in SERVICES] + [("action", n) for n in ACTIONS]
_EXT = {"msg": ".msg", "srv": ".srv", "action": ".action"}


@pytest.mark.parametrize(("kind", "name"), ALL, ids=[f"{k}/{n}" for k, n in ALL])
def test_interface_imports_with_type_support(kind, name):
    mod = importlib.import_module(f"difftransfer_interfaces.{kind}")
    cls = getattr(mod, name)  # AttributeError if the type was not generated
    if kind == "srv":
        rclpy.type_support.check_is_valid_srv_type(cls)
    # Loads the compiled C type support (raises NoTypeSupportImportedException if the
    # extension or one of its shared libraries is missing).
    rclpy.type_support.check_for_type_support(cls)
    for _, part in _message_classes(kind, name):
        rclpy.type_support.check_for_type_support(part)
        assert part._TYPE_SUPPORT is not None, part
        part()  # default construction works


@pytest.mark.parametrize(("kind", "name"), ALL, ids=[f"{k}/{n}" for k, n in ALL])
def test_generated_fields_match_sources(kind, name):
    """The installed build is not stale: every section has the source's fields, in order."""
    sections = _sections(SRC / kind / f"{name}{_EXT[kind]}")
    parts = _message_classes(kind, name)
    assert len(sections) == len(parts), f"{name}: {len(sections)} sections in the source"
    for (fields, constants), (part_name, cls) in zip(sections, parts, strict=True):
        assert list(cls.get_fields_and_field_types()) == fields, f"{name}.{part_name}"
        for const, value in constants.items():
            assert getattr(cls, const) == int(value), f"{name}.{part_name}.{const}"


def test_action_sequence_cdr_round_trip():
    from difftransfer_interfaces.msg import ActionSequence

    steps, m = 3, 2
    targets = [0.1 * i - 0.35 for i in range(steps * m)]
    msg = ActionSequence()
    msg.header.frame_id = "world"
    msg.header.stamp.sec = 12
    msg.header.stamp.nanosec = 345
    msg.task = "open_door"
    msg.scene_file = "scenes/open_door.xml"
    msg.scene_sha256 = "ab" * 32
    msg.delta = array.array("d", [0.01, -0.02, 0.0, 0.0, 1e-300, -0.5235987755982988])
    msg.control_dt = 0.02
    msg.joint_names = ["joint_1", "joint_2"]
    msg.steps = steps
    msg.actuator_targets = array.array("d", targets)
    msg.initial_qpos = [1.5707963267948966, -2.5e10]
    msg.initial_qvel = [0.0, -0.0]

    data = rclpy.serialization.serialize_message(msg)
    assert isinstance(data, bytes)
    # Six float64 of delta alone take 48 bytes: an empty or truncated payload is a failure.
    assert len(data) >= 8 * (6 + steps * m + 2 + 2)

    back = rclpy.serialization.deserialize_message(data, ActionSequence)
    assert type(back) is ActionSequence and back is not msg
    assert list(back.delta) == list(msg.delta)
    assert list(back.actuator_targets) == targets
    assert list(back.initial_qpos) == [1.5707963267948966, -2.5e10]
    assert list(back.initial_qvel) == [0.0, -0.0]
    assert back.control_dt == 0.02
    assert back.steps == steps
    assert list(back.joint_names) == ["joint_1", "joint_2"]
    assert (back.task, back.scene_file, back.scene_sha256) == (msg.task, msg.scene_file, msg.scene_sha256)
    assert (back.header.frame_id, back.header.stamp.sec, back.header.stamp.nanosec) == ("world", 12, 345)
    assert back == msg


def test_transfer_to_delta_status_constants():
    from difftransfer_interfaces.srv import TransferToDelta

    expected = {"STATUS_OK": 0, "STATUS_FAILED": 1, "STATUS_INVALID": 2, "STATUS_BUSY": 3}
    # The values written in the .srv (its response section) ...
    _, (_, srv_constants) = _sections(SRC / "srv" / "TransferToDelta.srv")
    assert {k: int(v) for k, v in srv_constants.items()} == expected
    # ... are exactly the STATUS_* constants of the generated response class.
    assert _constants(TransferToDelta.Response) == expected
    assert _constants(TransferToDelta.Request) == {}
    response = TransferToDelta.Response(status=TransferToDelta.Response.STATUS_BUSY)
    assert response.status == 3
