"""Rendering a shape task's result bag: the source object and the target object side by side."""

from pathlib import Path

import numpy as np
from viz_support import STEPS, short_result_bag

from ros_difftransfer.tasks import get_task
from ros_difftransfer.views import render

W, H = 160, 120  # the handle bar is a few pixels of a smaller picture
TASK = "open_drawer_handle"


def test_the_drawing_model_is_the_target_shape() -> None:
    task = get_task(TASK)
    point = np.zeros(task.dim)
    point[6] = 0.08  # the handle bar 8 cm farther out
    m0, _ = render.render_model(task, np.zeros(task.dim))
    m1, geoms = render.render_model(task, point)
    bar = m0.geom("drawer_middle_handle").id
    assert np.isclose(m0.geom_pos[bar][0] - m1.geom_pos[bar][0], 0.08)
    assert bar in geoms  # the bar moves with the drawer: ghosted at the goal too


def test_a_shape_bag_shows_the_source_object_then_the_target_object(tmp_path: Path) -> None:
    task = get_task(TASK)
    bag = short_result_bag(tmp_path / "run", TASK)
    _, delta, panels, _ = render.bag_panels(bag)
    assert [p.title for p in panels] == [
        "source object: demonstration",
        "target object: source actions",
        "target object: transferred",
    ]
    assert panels[0].point == (0.0,) * task.dim and panels[1].point is None and np.any(delta[6:])
    frames = render.render_frames(task, delta, panels, [0, STEPS - 1], width=W, height=H, labels=False)
    assert frames.shape == (2, H, 3 * W, 3)
    first = frames[0].astype(int)
    # At step 0 the arm stands the same in every panel: the left two differ by the object alone.
    assert (np.abs(first[:, :W] - first[:, W : 2 * W]).sum(axis=-1) > 30).sum() > 20  # pixels
