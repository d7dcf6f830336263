"""The live progress of a transfer: one line per hop, from run_transfer's hops or the action's feedback."""

import io
from types import SimpleNamespace

import numpy as np

from ros_difftransfer.bags import HopRecord
from ros_difftransfer.tasks import DEG, get_task
from ros_difftransfer.views.progress import HopProgress, RunsProgress, iterate, left_to_target

TASK = get_task("close_grill")
TARGET = np.array([0.12, -0.12, 0.0, 0.0, 0.0, -30 * DEG])


def _hop(i: int, iterations: int, accepted: bool = True, fraction: float = 0.5) -> HopRecord:
    return HopRecord(
        hop_index=i,
        delta=TARGET * fraction,
        iterations=iterations,
        loss=0.1,
        distance=1.25,
        accepted=accepted,
        q_value=0.0,
    )


def test_left_to_target_splits_translation_and_rotation() -> None:
    metres, radians = left_to_target(TARGET, np.zeros(6))
    assert np.isclose(metres, np.hypot(0.12, 0.12)) and np.isclose(radians, 30 * DEG)
    assert left_to_target(TARGET, TARGET) == (0.0, 0.0)


def test_one_line_per_hop_with_distance_left_iterations_of_budget_and_d() -> None:
    out = io.StringIO()
    with HopProgress(TASK, TARGET, 100, file=out) as progress:
        progress.on_hop(_hop(0, 3))
        progress.on_hop(_hop(1, 4, accepted=False, fraction=1.0))
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and progress.used == 7
    assert lines[0].startswith("hop  0") and "left  8.5 cm 15.0°" in lines[0] and "3 it, 3/100 of budget" in lines[0]
    assert "d 1.25°" in lines[0] and lines[0].endswith("accepted")
    assert "left  0.0 cm  0.0°" in lines[1] and "7/100 of budget" in lines[1] and lines[1].endswith("rejected")


def test_action_feedback_shows_the_same_line() -> None:
    """Feedback carries the run's iterations so far; the line shows the hop's own as the difference."""
    direct, via = io.StringIO(), io.StringIO()
    with HopProgress(TASK, TARGET, 100, file=direct) as a, HopProgress(TASK, TARGET, 100, file=via) as b:
        for i, (n, ok) in enumerate([(3, True), (4, False), (2, True)]):
            a.on_hop(_hop(i, n, ok))
            b.on_feedback(
                SimpleNamespace(
                    hop_index=i,
                    hop_delta=list(TARGET * 0.5),
                    loss=0.1,
                    distance=1.25,
                    iterations_so_far=a.used,
                    accepted=ok,
                )
            )
    assert direct.getvalue() == via.getvalue() and a.used == b.used == 9


def test_quiet_progress_writes_nothing() -> None:
    out = io.StringIO()
    with HopProgress(TASK, TARGET, 100, file=out, enabled=False) as progress:
        progress.on_hop(_hop(0, 3))
    assert out.getvalue() == "" and len(progress.lines) == 1


def test_the_bar_counts_iterations_of_the_budget() -> None:
    out = io.StringIO()
    with HopProgress(TASK, TARGET, 100, file=out, bar=True) as progress:
        progress.on_hop(_hop(0, 30))
    text = out.getvalue()
    assert "hop  0" in text and "30/100" in text and "close_grill" in text


def test_runs_progress_and_iterate() -> None:
    out = io.StringIO()
    with RunsProgress(2, "bench", file=out) as runs:
        runs.write("run 1 done")
        runs.advance()
    assert out.getvalue() == "run 1 done\n"
    assert list(iterate(["a", "b"], "tasks", file=out)) == ["a", "b"]
    silent = io.StringIO()
    with RunsProgress(2, "bench", file=silent, enabled=False) as runs:
        runs.write("nothing")
    assert silent.getvalue() == ""
