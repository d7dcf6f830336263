"""`plot BAG`: one PNG of the object joint, the path of sub-tasks and the per-hop cost."""

from pathlib import Path

import numpy as np
import pytest
from viz_support import short_result_bag

from ros_difftransfer.views.plot import default_plot_path, plot_bag


def test_plot_writes_a_png(tmp_path: Path) -> None:
    from PIL import Image

    bag = short_result_bag(tmp_path / "run")
    out = plot_bag(bag, dpi=40)
    assert out == default_plot_path(bag) == tmp_path / "run_plot.png"
    image = np.asarray(Image.open(out).convert("RGB"))
    assert image.shape[:2] == (176, 600) and image.std() > 10


def test_plot_refuses_a_demonstration_bag_and_a_non_png(tmp_path: Path) -> None:
    from ros_difftransfer.tasks import get_task

    with pytest.raises(ValueError, match="no source actions"):
        plot_bag(get_task("close_grill").source_bag, tmp_path / "demo.png")
    with pytest.raises(ValueError, match=r"a plot is a \.png"):
        plot_bag(short_result_bag(tmp_path / "run"), tmp_path / "plot.jpg")
