"""A task's YAML file: every field read and checked, the scene checked by the C engine, registered."""

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from ros_difftransfer.engine.demos import make_demo
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.engine.scene import scene_facts, scene_sha256
from ros_difftransfer.engine.task_files import load_task_file, register_task_file
from ros_difftransfer.sim.simulator import get_simulator
from ros_difftransfer.sim.transfer_step import transfer_step
from ros_difftransfer.tasks import ASSETS_DIR, DEG, TASK_NAMES, TaskFileError, get_task, kitchen_model_path
from ros_difftransfer.tasks import registry as tasks_module


def _copy_task(tmp_path: Path, name: str = "open_door", **changes) -> Path:
    """A copy of a built-in task file (renamed `<name>_copy`) with its scene files, and `changes` applied."""
    for f in ASSETS_DIR.glob("*.xml"):
        shutil.copy(f, tmp_path / f.name)
    doc = yaml.safe_load((ASSETS_DIR / f"{name}.yaml").read_text())
    doc["name"] = f"{name}_copy"
    for key, value in changes.items():
        if value is None:
            doc.pop(key)
        else:
            doc[key] = value
    path = tmp_path / f"{name}_copy.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.mark.parametrize("name", TASK_NAMES)
def test_builtin_tasks_are_the_yaml_files_in_assets(name: str) -> None:
    task = get_task(name)
    scene = kitchen_model_path() if task.kitchen else ASSETS_DIR / task.scene
    assert task.task_file == ASSETS_DIR / f"{name}.yaml" and task.scene_path == scene
    assert dataclasses.replace(load_task_file(task.task_file), scene_dir=None) == task


def test_a_copied_task_file_is_the_same_task_under_its_name(tmp_path) -> None:
    copy = load_task_file(_copy_task(tmp_path))
    door = get_task("open_door")
    assert copy.name == "open_door_copy" and copy.scene_path == tmp_path / "open_door.xml"
    assert dataclasses.replace(copy, name="open_door", scene_dir=None) == door
    assert scene_sha256(copy) == scene_sha256(door)
    assert copy.waypoints == door.waypoints and copy.bounds_high[5] == 45 * DEG


def test_register_task_file_is_idempotent_and_refuses_a_clash(registered_tasks, tmp_path, monkeypatch) -> None:
    path = _copy_task(tmp_path)
    task = register_task_file(path)
    assert get_task("open_door_copy") is task and register_task_file(path) is task
    other = tmp_path / "other"
    other.mkdir()
    with pytest.raises(TaskFileError, match="field 'name': a different task 'open_door_copy'"):
        register_task_file(_copy_task(other, goal=20.0))


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"goal": None}, "goal"),
        ({"goal": "thirty"}, "goal"),
        ({"gaol": 30.0}, "gaol"),
        ({"unit": "rad"}, "unit"),
        ({"unit": "m"}, "unit"),
        ({"object_joint": "door_hing"}, "object_joint"),
        ({"scene": "no_such.xml"}, "scene"),
        ({"steps": 0}, "steps"),
        ({"success_threshold": -1.0}, "success_threshold"),
        ({"bounds": {"low": [0, 0, 0, 0, 0], "high": [0, 0, 0, 0, 0, 0]}}, "bounds.low"),
        ({"bounds": {"low": [0, 0, 0, 0, 0, "5 degrees"], "high": [0, 0, 0, 0, 0, 0]}}, "bounds.low.dyaw"),
        ({"hard_target": [0.5, 0, 0, 0, 0, 0]}, "hard_target"),
        ({"waypoints": [{"step": 500, "position": [0, 0, 0]}]}, "waypoints"),
        ({"waypoints": [{"step": 5, "position": [0, 0]}]}, "waypoints[0].position"),
        (
            {
                "waypoints": [
                    {"arc": {"hinge": [0, 0, 0], "axis": "q", "radius": [0, 0, 1], "angles_deg": [0], "steps": [5]}}
                ]
            },
            "waypoints[0].arc.axis",
        ),
        ({"waypoints": None}, "waypoints"),
        ({"camera": {"distance": 0}}, "camera.distance"),
        ({"ros": {"frame": "panda_link0"}}, "ros.source_pose"),
        ({"ros": {"source_pose": {"position": [0, 0, 0], "orientation": [0, 0, 0, 2]}}}, "ros.source_pose.orientation"),
        ({"ros": {"joint_names": ["a", "b"]}}, "ros.joint_names"),
        ({"ros": {"frames": "world"}}, "ros.frames"),
    ],
)
def test_a_malformed_task_file_is_refused_naming_the_field(tmp_path, changes: dict, field: str) -> None:
    path = _copy_task(tmp_path, **changes)
    with pytest.raises(TaskFileError) as err:
        load_task_file(path)
    message = str(err.value)
    assert f"field '{field}'" in message and str(path) in message, message
    assert "\n" not in message


def test_a_task_file_that_is_not_yaml_is_refused_with_its_line(tmp_path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("name: x\ngoal: [1, 2\n")
    with pytest.raises(TaskFileError, match="not valid YAML"):
        load_task_file(path)
    with pytest.raises(FileNotFoundError, match="no task file"):
        load_task_file(tmp_path / "missing.yaml")


def test_a_task_file_with_a_source_bag_needs_no_waypoints(tmp_path) -> None:
    task = load_task_file(_copy_task(tmp_path, waypoints=None, source_bag="my_demo"))
    assert task.waypoints == () and task.source_bag == tmp_path / "my_demo"


def test_a_yaml_copy_of_open_door_transfers_exactly_like_the_builtin(registered_tasks, tmp_path, monkeypatch) -> None:

    copy = register_task_file(_copy_task(tmp_path))
    door = get_task("open_door")
    source = make_demo(copy)
    np.testing.assert_array_equal(source, make_demo(door))
    delta = np.array([0.03, -0.03, 0.0, 0.0, 0.0, 10 * DEG])
    ours, theirs = (transfer_step(get_simulator(t), source, delta, n_epoch=3, eps_t=1e-12) for t in (copy, door))
    assert ours.iterations == theirs.iterations == 3
    np.testing.assert_array_equal(ours.actions, theirs.actions)
    assert ours.loss == theirs.loss and ours.distance == theirs.distance


def test_the_readme_example_task_loads_and_its_demonstration_succeeds() -> None:

    task = load_task_file(ASSETS_DIR.parent / "examples" / "half_close_grill.yaml")
    assert task.scene_path.resolve() == (ASSETS_DIR / "close_grill.xml").resolve() and task.goal == 30.0
    assert replay(task, make_demo(task), np.zeros(6)).success


def test_without_its_assets_the_package_imports_and_names_the_missing_file(tmp_path, monkeypatch) -> None:
    """As colcon installs the Python package alone: the import works, get_task says what is missing."""
    monkeypatch.setattr(tasks_module, "ASSETS_DIR", tmp_path)
    monkeypatch.setattr(tasks_module, "TASKS", {})
    assert tasks_module._load_builtin() == TASK_NAMES and tasks_module.TASKS == {}
    with pytest.raises(FileNotFoundError, match="close_grill.yaml"):
        get_task("close_grill")


def test_a_tasks_budget_replaces_the_default_one_only() -> None:
    import dataclasses

    from ros_difftransfer.search.config import PathSearchConfig
    from ros_difftransfer.transfer.run import resolve_config

    kitchen, paper = get_task("kitchen_knob"), get_task("open_door")
    assert kitchen.budget == 60 and paper.budget == 0
    assert resolve_config(kitchen, None).budget == 60
    assert resolve_config(paper, None).budget == PathSearchConfig.budget
    assert resolve_config(kitchen, PathSearchConfig(budget=200)).budget == 200
    assert resolve_config(dataclasses.replace(paper, budget=7), None).budget == 7


def test_a_kitchen_scenes_near_must_be_a_positive_distance(tmp_path) -> None:
    doc = yaml.safe_load((ASSETS_DIR / "kitchen_knob.yaml").read_text())
    assert load_task_file(_copy_task(tmp_path, "kitchen_knob")).kitchen.near == doc["scene"]["franka_kitchen"]["near"]
    doc["scene"]["franka_kitchen"]["near"] = -0.01
    with pytest.raises(TaskFileError, match="field 'scene.franka_kitchen.near': must be > 0"):
        load_task_file(_copy_task(tmp_path, "kitchen_knob", scene=doc["scene"]))


def test_a_kitchen_scenes_guard_is_a_flag_that_needs_neighbours(tmp_path) -> None:
    doc = yaml.safe_load((ASSETS_DIR / "kitchen_knob.yaml").read_text())
    assert load_task_file(_copy_task(tmp_path, "kitchen_knob")).kitchen.guard is False
    doc["scene"]["franka_kitchen"]["guard"] = "yes"
    with pytest.raises(TaskFileError, match="field 'scene.franka_kitchen.guard': must be true or false"):
        load_task_file(_copy_task(tmp_path, "kitchen_knob", scene=doc["scene"]))
    doc["scene"]["franka_kitchen"]["guard"] = True
    del doc["scene"]["franka_kitchen"]["near"]
    with pytest.raises(TaskFileError, match="guard.*needs `near`"):
        load_task_file(_copy_task(tmp_path, "kitchen_knob", scene=doc["scene"]))


def test_a_task_files_ros_frame_places_its_poses_and_names_the_robots_joints(
    registered_tasks, tmp_path, monkeypatch
) -> None:
    from ros_difftransfer.tasks.pose import task_delta_of_pose

    names = [f"fr3_joint{i}" for i in range(1, 8)]
    # The robot's base frame: the door's base 0.5 m ahead of it, turned 90 degrees.
    ros = {
        "frame": "fr3_link0",
        "joint_names": names,
        "source_pose": {"position": [0.5, 0.0, 0.3], "orientation": [0, 0, 0.7071068, 0.7071068]},
    }
    task = register_task_file(_copy_task(tmp_path, ros=ros))
    assert task.robot_joint_names == names and task.joint_names == get_task("open_door").joint_names
    assert task.ros.frame == "fr3_link0"
    delta = task_delta_of_pose(
        task, scene_facts(task).base_pose0, "fr3_link0", [0.55, 0.0, 0.3], [0, 0, 0.7071068, 0.7071068]
    )
    # The door's base is unturned in the world and turned 90 degrees in the frame: the frame's x is the world's -y.
    np.testing.assert_allclose(delta, [0.0, -0.05, 0, 0, 0, 0], atol=1e-6)
    with pytest.raises(ValueError, match="header.frame_id: 'world' is not the frame"):
        task_delta_of_pose(task, scene_facts(task).base_pose0, "world", [0.5, 0.0, 0.3], [0, 0, 0, 1])
