"""A shape-only transfer through run_transfer: judged by a C replay on the target shape's exact
model, its bag's summary recording the shape."""

from pathlib import Path

import numpy as np
import yaml

from ros_difftransfer.bags import read_summary
from ros_difftransfer.engine.demos import load_source
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.tasks import get_task
from ros_difftransfer.transfer.run import run_transfer

FAR_HANDLE = [0, 0, 0, 0, 0, 0, 0.08, 0.0, 0.0]  # the handle bar 8 cm farther out


def test_a_far_handle_is_reached_by_the_default_where_the_source_actions_fail(tmp_path: Path) -> None:
    task = get_task("open_drawer_handle")
    source = replay(task, load_source(task).actuator_targets, FAR_HANDLE)
    assert not source.success  # measured: d = 0.069 m, the source pulls the far handle 7 cm short
    r = run_transfer(task, FAR_HANDLE, seed=0, out_dir=tmp_path, library=tmp_path / "lib.sqlite3")
    assert r.success and r.distance <= task.success_threshold
    assert r.library["start"] == "source" and r.library["added"] > 0
    judged = replay(task, r.actions, FAR_HANDLE)  # the run's verdict is this replay's
    assert judged.success and np.isclose(judged.distance, r.distance)
    on_source_shape = replay(task, r.actions, np.zeros(9)).object_joint[-1]
    assert abs(on_source_shape - judged.object_joint[-1]) > 1e-3  # the judge's model is the target shape's
    summary = read_summary(r.bag)
    assert summary.delta_target.tolist() == [float(v) for v in FAR_HANDLE]
    assert yaml.safe_load(summary.params_yaml)["shape"] == {"standoff": 0.08, "length": 0.0, "height": 0.0}
    assert len(yaml.safe_load(summary.params_yaml)["scale"]) == 9
    assert r.to_json()["shape"] == {"standoff": 0.08, "length": 0.0, "height": 0.0}
    nearby = [*FAR_HANDLE[:6], 0.085, 0.0, 0.0]  # the library's entry is nearer than the source's shape
    again = run_transfer(task, nearby, seed=0, write_bag=False, library=tmp_path / "lib.sqlite3")
    assert again.library["start"] == r.library["added"] and again.library["start_delta"] == FAR_HANDLE
    assert again.success == replay(task, again.actions, nearby).success


def test_direct_takes_a_shape_target_through_the_registry() -> None:
    task = get_task("open_drawer_handle")
    r = run_transfer(task, FAR_HANDLE, method="direct", seed=0, write_bag=False)
    assert r.method == "direct" and len(r.hops[0].delta) == 9
    assert r.success == replay(task, r.actions, FAR_HANDLE).success
