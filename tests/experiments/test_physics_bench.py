"""bench physics: the settings sweep of a kitchen scene, and its page."""

import numpy as np

from ros_difftransfer.engine.demos import load_source
from ros_difftransfer.engine.replay import replay
from ros_difftransfer.experiments import physics_bench
from ros_difftransfer.tasks import get_task


def test_the_settings_sweep_replays_the_demonstration_under_each_setting() -> None:
    task = get_task("kitchen_slide_cabinet")
    actions = load_source(task).actuator_targets
    rows = physics_bench.settings_sweep(task, actions)
    assert len(rows) == len(physics_bench.SWEEP_STEPS) * len(physics_bench.SWEEP_ITERATIONS) * 2
    (own,) = [
        r
        for r in rows
        if (r["timestep"], r["iterations"], r["pads"]) == (task.kitchen.timestep, task.kitchen.iterations, "all")
    ]
    q = replay(task, actions, np.zeros(6)).object_joint[-1]
    assert np.isclose(own["final"], task.to_unit(q)) and not task.kitchen.pads  # the task's: every pad
    assert len({round(r["final"], 6) for r in rows}) > 1  # the settings do change the outcome


def test_the_page_has_a_row_per_task_and_the_sweep() -> None:
    row = {
        "task": "kitchen_slide_cabinet",
        "timestep": 0.008,
        "solver_iterations": 4,
        "substeps": 5,
        "contact_pairs": 112,
        "mjx_vs_c_max": 0.001,
        "unit": "m",
        "gradient": {"median_best_relative_error": 0.01, "grad_norm": 2.0},
        "ms_per_rollout": 300.0,
        "ms_per_rollout_in_batch_64": 90.0,
        "ms_per_value_and_grad": 3000.0,
        "benchmark_source": {"state": [0.41], "distance": 0.04, "success": True},
        "own_source": {"distance": 0.06},
        "settings": [
            {"timestep": 0.008, "iterations": 4, "pads": "all", "final": 0.43, "success": True},
            {"timestep": 0.008, "iterations": 4, "pads": "four", "final": 0.42, "success": True},
        ],
        "source_untransferred": {"targets": 21, "own": 21, "benchmark": 20},
    }
    info = {
        "machine": {"host": "h", "cpus": 2, "backend": "cpu", "jax": "0.10.2"},
        "commit": "abc",
        "load_average": [1.0, 1.0, 1.0],
        "rows": [row],
    }
    page = physics_bench.physics_markdown(info)
    assert "| kitchen_slide_cabinet | 8 ms, 4, 5, 112 |" in page and "| 8 ms | 4 | 0.43 | 0.42 |" in page
    assert "solve 21 of the 21 held-out targets by the project's judge and 20 by the benchmark's" in page


def test_a_run_of_some_tasks_keeps_the_others_rows_with_their_commit(tmp_path) -> None:
    import json

    previous = tmp_path / "physics_cpu.json"
    previous.write_text(
        json.dumps({"commit": "old", "rows": [{"task": "kitchen_microwave", "x": 1}, {"task": "kitchen_knob", "x": 2}]})
    )
    rows = physics_bench.merged([{"task": "kitchen_knob", "x": 3}], previous, "new")
    assert rows == [
        {"task": "kitchen_knob", "x": 3, "commit": "new"},
        {"commit": "old", "task": "kitchen_microwave", "x": 1},
    ]
    assert physics_bench.merged([{"task": "kitchen_knob"}], tmp_path / "none.json", "new") == [
        {"task": "kitchen_knob", "commit": "new"}
    ]
