"""Rendering a result bag: frames of the asked size, source and transferred replays that differ,
the goal ghosted, MP4/GIF/PNG files, and a one-line error where no OpenGL can be had."""

from pathlib import Path

import numpy as np
import pytest
from viz_support import STEPS, short_result_bag

from ros_difftransfer.tasks import get_task
from ros_difftransfer.views import render

W, H = 64, 48


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return short_result_bag(tmp_path_factory.mktemp("render") / "run")


@pytest.fixture(scope="module")
def frames(bag: Path) -> np.ndarray:
    task, delta, panels, _ = render.bag_panels(bag)
    return render.render_frames(task, delta, panels, [0, STEPS - 1], width=W, height=H, labels=False)


def test_frames_have_the_asked_size_and_the_panels_differ(frames: np.ndarray) -> None:
    assert frames.shape == (2, H, 2 * W, 3) and frames.dtype == np.uint8
    source, transferred = frames[-1][:, :W].astype(int), frames[-1][:, W:].astype(int)
    assert np.abs(source - transferred).mean() > 1.0  # the arm turned by 0.4 rad on the right
    assert np.abs(frames[0][:, W:].astype(int) - transferred).mean() > 0.5  # and moved over the replay
    assert frames.std() > 10  # a scene, not a blank image


def test_the_goal_is_ghosted(bag: Path) -> None:
    task, delta, panels, _ = render.bag_panels(bag)
    with_ghost = render.render_frames(task, delta, panels[:1], [0], width=W, height=H, labels=False)
    original = render.GHOST_ALPHA
    try:
        render.GHOST_ALPHA = 0.0
        without = render.render_frames(task, delta, panels[:1], [0], width=W, height=H, labels=False)
    finally:
        render.GHOST_ALPHA = original
    assert np.abs(with_ghost.astype(int) - without.astype(int)).sum() > 0


def test_the_moving_part_is_the_object_joints_subtree() -> None:
    task = get_task("close_grill")
    m, geoms = render.render_model(task, np.zeros(6))
    assert [m.geom(g).name for g in geoms] == ["lid"]


@pytest.mark.parametrize("suffix, count", [(".png", 1), (".gif", 2), (".mp4", 2)])
def test_render_bag_writes_each_format(bag: Path, tmp_path: Path, suffix: str, count: int) -> None:
    import imageio.v3 as iio

    out = render.render_bag(bag, tmp_path / f"replay{suffix}", width=W, height=H, fps=100 / (STEPS // 2))
    assert out.is_file()
    images = iio.imread(out, index=None, **({"plugin": "FFMPEG"} if suffix == ".mp4" else {}))
    images = images[None] if images.ndim == 3 else images
    assert images.shape[0] == count and images.shape[1:3] == (H, 2 * W)


def test_frame_steps_are_every_stride_and_the_last() -> None:
    assert render.frame_steps(10, 0.01, 25.0).tolist() == [3, 7, 9]
    assert render.frame_steps(3, 0.01, 1000.0).tolist() == [0, 1, 2]


def test_bad_outputs_and_sizes_are_refused(bag: Path, tmp_path: Path) -> None:
    with pytest.raises(render.RenderError, match=r"\.mp4, \.gif, \.png"):
        render.render_bag(bag, tmp_path / "replay.avi")
    with pytest.raises(render.RenderError, match="even"):
        render.render_bag(bag, tmp_path / "replay.png", width=63)


def test_no_gl_is_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MUJOCO_GL", "wgl")
    with pytest.raises(render.RenderError, match="MUJOCO_GL='wgl' is not one of"):
        render._gl_context(W, H)

    def broken(*_args: object) -> None:
        raise OSError("libEGL.so.1: cannot open shared object file\nmore detail")

    import mujoco.egl

    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.setattr(mujoco.egl, "GLContext", broken)
    with pytest.raises(render.RenderError) as err:
        render._gl_context(W, H)
    assert "no OpenGL context through MUJOCO_GL=egl (libEGL.so.1" in str(err.value) and "\n" not in str(err.value)


def test_a_kitchen_replay_is_drawn_with_the_whole_kitchen() -> None:
    """The kitchen scene is drawn from the benchmark's full visual model (the simulated one keeps
    only its colliding geoms), so the robot and the kitchen are seen and the demonstration moves."""
    from ros_difftransfer.engine.demos import load_source
    from ros_difftransfer.engine.replay import replay

    task = get_task("kitchen_light_switch")
    rep = replay(task, load_source(task).actuator_targets, np.zeros(6))
    m, geoms = render.render_model(task, np.zeros(6))
    assert m.ngeom > 200 and len(geoms) >= 1  # the switch's lever is the ghosted moving part
    frames = render.render_frames(
        task, np.zeros(6), [render.Panel("demo", rep)], [0, task.steps - 1], width=W, height=H, labels=False
    )
    assert frames.std() > 10 and np.abs(frames[0].astype(int) - frames[1].astype(int)).mean() > 0.5
