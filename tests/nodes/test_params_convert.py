"""config/params.yaml against the nodes' declared parameters, and the message conversions.

No DDS traffic: only message classes and the node modules' parameter tables.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from ros_support import REPO, SKIP_REASON, TASK

pytestmark = pytest.mark.ros
if SKIP_REASON:
    pytest.skip(SKIP_REASON, allow_module_level=True)

from ros_difftransfer.nodes import convert, messages  # noqa: E402
from ros_difftransfer.tasks import get_task, types  # noqa: E402


def _declared() -> dict[str, dict]:
    """Node name -> {parameter: default} of every launched node, as its module declares them."""
    from ros_difftransfer.nodes.spec import LAUNCHED

    return {spec.name: {k: v for k, (v, _) in spec.parameters().items()} for spec in LAUNCHED}


def test_params_yaml_is_generated_from_the_declared_parameters():
    from ros_difftransfer.nodes.params import params_yaml

    assert (REPO / "config" / "params.yaml").read_text() == params_yaml(), (
        "config/params.yaml is stale: regenerate it with `python -m ros_difftransfer.nodes.params`"
    )


def test_params_yaml_holds_every_parameter_with_its_default():
    params = yaml.safe_load((REPO / "config" / "params.yaml").read_text())
    declared = _declared()
    assert list(params) == list(declared) == ["difftransfer_sim", "difftransfer_transfer", "difftransfer_planner"]
    for node, defaults in declared.items():
        values = params[node]["ros__parameters"]
        assert values.keys() == defaults.keys(), node
        for name, default in defaults.items():
            assert values[name] == default, (node, name)
            # ROS refuses an integer for a double parameter: floats must be written as floats.
            assert type(values[name]) is type(default) or (isinstance(default, list) and not default), (node, name)


def test_every_path_search_hyper_parameter_is_a_planner_parameter():
    import dataclasses

    from ros_difftransfer.nodes import planner_node
    from ros_difftransfer.search.config import PathSearchConfig

    fields = {f.name for f in dataclasses.fields(PathSearchConfig)}
    assert set(planner_node.config_defaults()) == fields <= set(planner_node.PARAMETERS)


def test_action_sequence_round_trip():
    from ros_difftransfer.engine.demos import load_source

    record = load_source(get_task(TASK))
    msg = messages.record_to_msg(record)
    assert msg.steps == record.steps and len(msg.actuator_targets) == record.actuator_targets.size
    assert messages.msg_to_record(msg) == record
    task, actions, delta = convert.actions_from_msg(msg)
    assert (
        task.name == TASK and np.array_equal(actions, record.actuator_targets) and np.array_equal(delta, record.delta)
    )
    view = messages.from_f64(msg.actuator_targets)
    assert view.dtype == np.float64 and not view.flags.owndata  # read back without a copy


@pytest.mark.parametrize(
    "change, fragment",
    [
        ({"task": "open_fridge"}, "unknown task"),
        ({"task": ""}, "no task given"),
        ({"delta": [0.0] * 5}, "6 values"),
        ({"delta": [math.nan] + [0.0] * 5}, "finite"),
        ({"delta": [0.0, 0.0, 0.3, 0.0, 0.0, 0.0]}, "outside the bounds"),
        ({"actuator_targets": [], "steps": 0}, "empty"),
        ({"steps": get_task(TASK).steps - 1}, "needs T x m"),
        ({"actuator_targets": [0.0] * 7}, "needs T x m"),
        ({"actuator_targets": [math.inf] * (get_task(TASK).steps * 7)}, "finite"),
        ({"joint_names": ["a"] * 7}, "joint_names"),
        ({"initial_qpos": [0.0] * 7}, "home posture"),
        ({"initial_qvel": [1.0] * 7}, "at rest"),
        ({"scene_file": "/etc/passwd"}, "actions.scene_file: task close_grill is simulated in 'close_grill.xml'"),
        ({"scene_sha256": "f" * 64}, "actions.scene_sha256: 'f{64}' is not the hash"),
        ({"control_dt": math.nan}, "actions.control_dt: task close_grill steps at 0.01 s"),
        ({"control_dt": 0.02}, "actions.control_dt"),
    ],
)
def test_malformed_action_sequences_are_refused_with_a_message(change, fragment):
    from ros_difftransfer.engine.demos import load_source

    msg = messages.record_to_msg(load_source(get_task(TASK)))
    for key, value in change.items():
        setattr(
            msg,
            key,
            messages.f64(value) if key in ("delta", "actuator_targets", "initial_qpos", "initial_qvel") else value,
        )
    with pytest.raises(ValueError, match=fragment):
        convert.actions_from_msg(msg)


def test_empty_scene_fields_mean_the_tasks_own():
    from ros_difftransfer.engine.demos import load_source

    msg = messages.record_to_msg(load_source(get_task(TASK)))
    msg.scene_file, msg.scene_sha256, msg.control_dt = "", "", 0.0
    assert convert.actions_from_msg(msg)[0].name == TASK


def test_echoed_values_are_cut_short():
    assert types.short("abc") == "'abc'"
    text = types.short("x" * 100_000)
    assert len(text) < types.ECHO_LIMIT + 40 and text.endswith("... (100002 characters)")
    with pytest.raises(ValueError, match=r"^task: unknown task 'yyy.*\(50002 characters\): choose one of"):
        convert.check_task("y" * 50_000)


@pytest.mark.parametrize(
    "path, fragment",
    [
        ("/tmp/" + "a" * 300, "source_bag: cannot use the path '/tmp/aaa"),
        ("/no/such/bag", "source_bag: '/no/such/bag' does not exist"),
        ("/etc/passwd", "is not a source demonstration of task close_grill: not an .mcap file"),
        ("/dev/null", "is not a source demonstration of task close_grill"),
        (str(REPO / "bags" / "open_door_source"), "the bag holds actions for task 'open_door'"),
    ],
)
def test_a_source_bag_that_is_not_a_demonstration_of_the_task_is_invalid(path, fragment):
    with pytest.raises(ValueError, match=fragment.replace("(", r"\(").replace(".", r"\.")) as refused:
        convert.check_source_bag(get_task(TASK), path)
    assert len(str(refused.value)) < 400


def test_a_source_bag_of_the_task_is_its_demonstration():
    record = convert.check_source_bag(get_task(TASK), str(REPO / "bags" / f"{TASK}_source"))
    assert record is not None and record.task == TASK
    assert convert.check_source_bag(get_task(TASK), "") is None


def test_path_hop_and_path_messages():
    from ros_difftransfer.search.result import HopLog

    hop = HopLog(
        hop_index=3,
        delta=np.arange(6) * 0.01,
        iterations=7,
        loss=0.5,
        distance=0.7,
        accepted=True,
        q_value=-1.5,
        depth=2,
    )
    msg = messages.hop_to_msg(hop)
    back = messages.hop_from_msg(msg)
    assert (back.hop_index, back.iterations, back.loss, back.distance, back.accepted, back.q_value) == (
        3,
        7,
        0.5,
        0.7,
        True,
        -1.5,
    )
    assert np.array_equal(back.delta, hop.delta)
    path = messages.path_msg(TASK, "diff-transfer", [0.1] * 6, [hop, hop])
    assert [h.hop_index for h in path.hops] == [3, 3] and list(path.delta_target) == [0.1] * 6


def test_status_constants_agree_with_the_interfaces():
    from difftransfer_interfaces.action import Transfer
    from difftransfer_interfaces.srv import Rollout, RolloutGrad, TransferStep, TransferToDelta

    for srv in (Rollout, RolloutGrad, TransferStep, TransferToDelta):
        r = srv.Response
        assert (r.STATUS_OK, r.STATUS_FAILED, r.STATUS_INVALID, r.STATUS_BUSY) == (
            messages.STATUS_OK,
            messages.STATUS_FAILED,
            messages.STATUS_INVALID,
            messages.STATUS_BUSY,
        )
    assert Transfer.Result.STATUS_CANCELED == messages.STATUS_CANCELED
    assert (Transfer.Result.STATUS_OK, Transfer.Result.STATUS_BUSY) == (messages.STATUS_OK, messages.STATUS_BUSY)
