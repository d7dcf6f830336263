"""Result bags carry the replay as MarkerArray and TF: one message each per replay frame, a TF tree
that composes to the bodies' poses, markers that sit on the geoms, and the old topics unchanged."""

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from scipy.spatial.transform import Rotation

from ros_difftransfer.bags import (
    TOPIC_ACTIONS,
    TOPIC_JOINT_STATES,
    TOPIC_SCENE_MARKERS,
    TOPIC_SOURCE_ACTIONS,
    TOPIC_SUMMARY,
    TOPIC_TF,
    TYPE_MARKER_ARRAY,
    TYPE_TF_MESSAGE,
    bag_info,
)
from ros_difftransfer.engine.demos import load_source
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.engine.scene import load_model, scene_info
from ros_difftransfer.engine.scene_markers import WORLD_FRAME, replay_scene
from ros_difftransfer.search.result import RunResult
from ros_difftransfer.tasks import get_task
from ros_difftransfer.tasks.pose import base_pose
from ros_difftransfer.transfer.run import save_result_bag

STEPS = 10
TASK = get_task("open_door")
DELTA = np.array(TASK.hard_target)


@pytest.fixture(scope="module")
def rep():
    return replay(TASK, load_source(TASK).actuator_targets[:STEPS], DELTA)


@pytest.fixture(scope="module")
def bag(rep, tmp_path_factory: pytest.TempPathFactory) -> Path:
    source = load_source(TASK)
    result = RunResult.of_hops(
        method="direct",
        seed=0,
        delta_target=DELTA,
        success=False,
        reason="test",
        actions=source.actuator_targets[:STEPS],
        path=[np.zeros(6)],
        hops=[],
        rollouts=1,
        wall_s=0.0,
        config={},
    )
    result = dataclasses.replace(result, task=TASK.name, distance=rep.distance, distance_unit=TASK.unit, replay=rep)
    return save_result_bag(result, TASK, source, tmp_path_factory.mktemp("markers"))


def _messages(bag: Path, topic: str) -> list:
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [store.deserialize_cdr(raw, conn.msgtype) for conn, _, raw in reader.messages(conns)]


def test_markers_and_tf_read_back_with_rosbags_one_per_replay_frame(bag: Path) -> None:
    arrays, tfs = _messages(bag, TOPIC_SCENE_MARKERS), _messages(bag, TOPIC_TF)
    assert len(arrays) == len(tfs) == STEPS
    children = {t.child_frame_id for t in tfs[0].transforms}
    parents = {t.header.frame_id for t in tfs[0].transforms}
    assert WORLD_FRAME in parents and parents <= children | {WORLD_FRAME}
    assert {"panda_link7", "object_base", "door"} <= children
    for array, tf in zip(arrays, tfs, strict=True):
        assert len(array.markers) == len(arrays[0].markers) >= 20
        assert {m.header.frame_id for m in array.markers} <= children | {WORLD_FRAME}
        assert all(m.frame_locked and m.action == 0 for m in array.markers)
        assert (array.markers[0].header.stamp.sec, array.markers[0].header.stamp.nanosec) == (
            tf.transforms[0].header.stamp.sec,
            tf.transforms[0].header.stamp.nanosec,
        )
    assert {m.ns for m in arrays[0].markers} == {"robot", "object"}
    info = {t["name"]: t for t in bag_info(bag)["topics"]}
    assert info[TOPIC_SCENE_MARKERS]["type"] == TYPE_MARKER_ARRAY and info[TOPIC_TF]["type"] == TYPE_TF_MESSAGE


def test_the_other_topics_are_unchanged(bag: Path) -> None:
    info = {t["name"]: t["count"] for t in bag_info(bag)["topics"]}
    assert info[TOPIC_ACTIONS] == info[TOPIC_SOURCE_ACTIONS] == info[TOPIC_SUMMARY] == 1
    assert info[TOPIC_JOINT_STATES] == STEPS


def _compose(tf: dict, frame: str) -> tuple[np.ndarray, Rotation]:
    """The world pose of `frame` from the parent -> child transforms `tf`."""
    if frame == WORLD_FRAME:
        return np.zeros(3), Rotation.identity()
    parent, p, r = tf[frame]
    pp, pr = _compose(tf, parent)
    return pp + pr.apply(p), pr * r


def test_tf_composes_to_the_bodies_poses_and_markers_sit_on_their_geoms(rep) -> None:
    shapes, frames = replay_scene(TASK, rep, DELTA)
    m = load_model(TASK)
    info = scene_info(TASK, m)
    m.body_pos[info.base_body], m.body_quat[info.base_body] = base_pose(info.base_pos0, info.base_quat0, DELTA)
    d = mujoco.MjData(m)
    k = STEPS - 1
    d.qpos[:] = rep.qpos[k]
    mujoco.mj_kinematics(m, d)
    frame = frames[k]
    tf = {
        c: (p, t, Rotation.from_quat(q))
        for p, c, t, q in zip(frame.parents, frame.children, frame.translations, frame.rotations, strict=True)
    }
    for b in range(1, m.nbody):
        pos, rot = _compose(tf, m.body(b).name)
        np.testing.assert_allclose(pos, d.xpos[b], atol=1e-9)
        np.testing.assert_allclose(rot.as_matrix(), d.xmat[b].reshape(3, 3), atol=1e-9)
    boxes = [s for s in shapes if s.id % 3 == 0 and s.shape == 1]
    assert any(s.id == 3 * m.geom("door_panel").id and s.frame_id == "door" for s in boxes)
    for s in boxes:
        g = s.id // 3
        pos, rot = _compose(tf, s.frame_id)
        np.testing.assert_allclose(pos + rot.apply(s.position), d.geom_xpos[g], atol=1e-9)
        np.testing.assert_allclose(s.scale, 2 * m.geom_size[g], atol=1e-12)
