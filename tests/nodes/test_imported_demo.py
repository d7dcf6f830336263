"""A demonstration imported from another program's JointState bag, transferred by the nodes over real DDS.

The bag is written by rosbags' own writer with the FR3's joint names at 2.5 times the task's
control rate (tests/test_demo_import.py's helpers), imported with `demos import --joint-map`,
and given to the planner as its `source_bag` for a held-out target.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from ros_support import SKIP_REASON, TASK

pytestmark = pytest.mark.ros
if SKIP_REASON:
    pytest.skip(SKIP_REASON, allow_module_level=True)

from test_demo_import import FR3, JOINT_MAP, foreign_recording, write_joint_state_bag  # noqa: E402

from ros_difftransfer import cli  # noqa: E402
from ros_difftransfer.bags import TOPIC_SOURCE_ACTIONS, read_actions  # noqa: E402
from ros_difftransfer.engine import demos
from ros_difftransfer.engine.replay import replay  # noqa: E402
from ros_difftransfer.tasks import get_task, random_targets  # noqa: E402

#: The held-out target: a seeded draw over the task's bounds, scaled down to this fraction of them.
SEED, FRACTION = 22, 0.2


def test_an_imported_demonstration_transfers_to_a_held_out_target_through_the_nodes(
    ros_nodes, tmp_path: Path, capsys
) -> None:
    from ros_difftransfer.nodes.client import transfer_via_ros

    task = get_task(TASK)
    times, positions, _ = foreign_recording(TASK)
    bag = write_joint_state_bag(tmp_path / "recorded", times, FR3 + ["fr3_finger_joint1"], positions, "sqlite3")
    assert (
        cli.main(["demos", "import", str(bag), "--task", TASK, "--joint-map", JOINT_MAP, "--out", str(tmp_path)]) == 0
    ), capsys.readouterr().err
    source = tmp_path / f"{TASK}_source"
    imported = demos.load_source(task, source).actuator_targets
    assert np.abs(imported - demos.load_source(task).actuator_targets).max() > 1e-2  # not the built-in one

    target = random_targets(task, 1, seed=SEED)[0] * FRACTION
    assert not np.allclose(target, task.hard_target) and np.abs(target).max() > 0.01
    result = transfer_via_ros(TASK, target.tolist(), source_bag=str(source), timeout=900.0)
    assert result["success"], result
    out = Path(result["bag"])
    np.testing.assert_array_equal(read_actions(out, TOPIC_SOURCE_ACTIONS).actuator_targets, imported)
    final = read_actions(out)
    np.testing.assert_allclose(final.delta, target)
    rep = replay(task, final.actuator_targets, target)  # success is the C engine's verdict
    assert rep.success and rep.distance == pytest.approx(result["distance"], abs=1e-6)
