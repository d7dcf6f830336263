"""bench library: its streams on a real task (three targets), its table and its command line."""

import json

from ros_difftransfer import cli
from ros_difftransfer.experiments.library_bench import STREAM_SEED, WARM_SEED, bench_library, markdown, ratios
from ros_difftransfer.tasks import PAPER_TASKS


def test_the_streams_use_the_library_only_where_they_have_one(tmp_path) -> None:
    report = bench_library(["close_grill"], 3, out_dir=tmp_path)
    row = report["tasks"][0]
    assert row["task"] == "close_grill" and row["targets"] == 3
    assert row["none"]["from_entry"] == 0  # no library, every run from the source
    assert row["cold"]["runs"][0]["start"] == "source"  # an empty library has nothing to offer
    assert row["cold"]["from_entry"] >= 1  # by its third target the stream's own successes are nearer
    for label in ("none", "cold", "fill", "warm"):
        runs = row[label]["runs"]
        assert len(runs) == 3 and row[label]["successes"] == sum(r["success"] for r in runs)
        assert all(r["N"] >= 1 for r in runs)
    for r in row["cold"]["runs"] + row["warm"]["runs"]:  # an entry is used only when nearer than the source
        assert r["source_distance"] is not None  # the library was consulted
        if r["start"] == "entry":
            assert r["start_distance"] < r["source_distance"]
        else:
            assert r["start_distance"] == r["source_distance"]
    saved = json.loads((tmp_path / "library_cpu.json").read_text())
    assert saved["tasks"][0]["none"]["runs"] == row["none"]["runs"]
    assert "| close_grill | warm |" in (tmp_path / "library_cpu.md").read_text()


def test_the_table_gives_the_ratios_to_no_library() -> None:
    stream = {"targets": 4, "successes": 4, "from_entry": 0}
    row = {
        "task": "open_drawer",
        "none": {**stream, "mean_N": 10.0, "mean_wall_s": 4.0},
        "cold": {**stream, "mean_N": 5.0, "mean_wall_s": 2.0, "from_entry": 3},
        "fill": {**stream, "mean_N": 6.0, "mean_wall_s": 3.0},
        "warm": {**stream, "mean_N": 2.0, "mean_wall_s": 0.5, "from_entry": 4},
    }
    assert ratios(row) == {"cold": {"N": 2.0, "wall": 2.0}, "warm": {"N": 5.0, "wall": 8.0}}
    report = {
        "method": "diff-transfer",
        "targets": 4,
        "commit": "abc",
        "date": "today",
        "wall_s": 5.0,
        "load_start": [1.0],
        "load_end": [1.0],
        "tasks": [row],
        "machine": {"backend": "cpu", "device": "cpu", "cpus": 2, "jax": "0.10.2"},
    }
    text = markdown(report)
    assert "| open_drawer | warm | 4/4 | 2.0 | 0.5 | 4 | 5.0 | 8.0 |" in text
    assert f"seed {STREAM_SEED}" in text and f"seed {WARM_SEED}" in text


def test_bench_library_reaches_its_function(monkeypatch, capsys) -> None:
    import ros_difftransfer.experiments.library_bench as library_bench

    seen = {}
    monkeypatch.setattr(library_bench, "bench_library", lambda *a, **k: seen.__setitem__("bench", (a, k)))
    assert cli.main(["bench", "library", "--tasks", "open_drawer", "--targets", "7"]) == 0
    assert seen["bench"][0] == (["open_drawer"], 7) and seen["bench"][1]["method"] is None
    assert cli.main(["bench", "library"]) == 0
    assert seen["bench"][0] == (list(PAPER_TASKS), library_bench.N_TARGETS)  # as its help says: the paper's tasks
    assert cli.main(["bench", "library", "--methods", "cem", "mppi"]) == 2
    assert "bench library measures one method at a time" in capsys.readouterr().err
