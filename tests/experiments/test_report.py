"""results/README.md's tables: a small committed fixture renders to the committed text exactly."""

from pathlib import Path

from ros_difftransfer.engine import judge as kitchen
from ros_difftransfer.experiments import kitchen_report, protocol, report, shape_report, tables

FIXTURES = Path(__file__).parents[1] / "fixtures"


def test_the_renderer_reproduces_the_committed_fixture() -> None:
    runs = protocol.read_runs(FIXTURES / "report_runs.jsonl")
    assert report.render(runs, n_targets=1, seeds=2) == (FIXTURES / "report_expected.md").read_text()


def test_the_numbers_are_the_runs_own() -> None:
    runs = protocol.read_runs(FIXTURES / "report_runs.jsonl")
    text = report.render(runs, n_targets=1, seeds=2)
    # default on Open Door: N 10 and 15 per target -> 12.5 ± 2.5 over its 4 successes
    assert "| Open Door | Diff-Transfer (default) | 4/4 | 12.5 ± 2.5 |" in text
    # CEM solved t00 only: per solved run 3.2 s of wall over 2 (its failures' time counts), the
    # default 6.0 s over 4; both solved 2 pairs; the default's steps there are 30000 + 3000
    assert "| Open Door | CEM | 4/4 / 2/4 | 1.50 / 1.60 | 2 | 1.50 / 0.80 | 33000 / 28800 |" in text
    # the hard target is Direct's zero-gradient target
    r = tables.Runs(runs)
    assert r.zero_gradient_targets("open_door") == {"hard"}
    assert "Every run of Diff-Transfer (default) succeeded." in text
    # Direct solved t00 in 7 iterations, the default in 10 and 15: its mean is above Direct's there
    assert "| Open Door | solved | 1 | 1/1, 7.0 | 2/2, 12.5 |" in text
    assert "Direct's N: Open Door t00 (12.5 against 7)." in text
    slower = [dict(x, iterations=20) if x["method"] == "direct" else x for x in runs]
    assert "Direct's N: none." in report.render(slower, n_targets=1, seeds=2)
    failed = [dict(x, success=False, reason="budget exhausted") if x["method"] == "diff-transfer" else x for x in runs]
    assert "Failed runs of Diff-Transfer (default) (5):" in report.render(failed)


def test_the_readme_blocks_are_filled_between_their_markers_only() -> None:
    runs = protocol.read_runs(FIXTURES / "report_runs.jsonl")
    text = (
        "intro\n<!-- protocol:summary -->\nold table\n<!-- /protocol:summary -->\n"
        "after\n<!-- protocol:peers -->x<!-- /protocol:peers -->"
    )
    filled = report.fill_readme(text, runs, n_targets=1, seeds=2)
    assert filled.startswith("intro\n<!-- protocol:summary -->\n| method |") and "old table" not in filled
    assert "\nafter\n" in filled and "| task | peer |" in filled
    assert report.fill_readme(filled, runs, n_targets=1, seeds=2) == filled  # filling again changes nothing
    assert report.fill_readme("no markers", runs) == "no markers"


def test_the_kitchen_tables_count_each_judge_and_what_parts_them() -> None:
    base = protocol.read_runs(FIXTURES / "report_runs.jsonl")[0]

    def run(target: str, own: bool, *chain: bool) -> dict:
        return dict(
            base,
            task="kitchen_microwave",
            method="diff-transfer",
            target=target,
            success=own,
            benchmark="microwave",
            benchmark_success=chain[-1],
            benchmark_distance=0.1 if chain[-1] else 0.6,
            judge_chain={stage: {"success": v, "distance": 0.0} for stage, v in zip(kitchen.CHAIN, chain, strict=True)},
        )

    runs = [
        run("t00", True, True, True, True, True, True, True, True),
        run("t01", True, True, True, True, False, False, False, False),
        run("t02", True, True, True, True, False, False, False, False),
        run("t03", False, False, False, True, True, True, True, True),
    ]
    r = tables.Runs(runs)
    assert "| kitchen_microwave | Diff-Transfer (default) | 4 | 3 | 2 | 1 | 2 | 1 |" in "\n".join(
        kitchen_report.kitchen_table(r)
    )
    assert "| kitchen_microwave | Diff-Transfer (default) | 3 | 0 | 0 | 1 | 2 | 0 | 0 | 0 | 0 |" in "\n".join(
        kitchen_report.judges_table(r)
    )
    assert kitchen_report.judges_table(tables.Runs(runs[:1])) == []
    seeded = [*runs, dict(runs[0], seed=1), dict(runs[1], seed=1, method="cem")]
    by_seed = "\n".join(kitchen_report.kitchen_seed_table(tables.Runs(seeded)))
    assert "| method | seed 0 | seed 1 |" in by_seed
    assert "| Diff-Transfer (default) | 3 / 2 of 4 | 1 / 1 of 1 |" in by_seed
    assert "| CEM | – | 1 / 0 of 1 |" in by_seed
    assert kitchen_report.kitchen_seed_table(tables.Runs([base])) == []
    gpu = dict(runs[0], seed=3, wall_s=1.0, machine={"backend": "gpu", "device": "NVIDIA H200", "cpus": 16})
    mixed = tables.Runs([dict(x, wall_s=10.0) for x in runs] + [gpu])
    table = kitchen_report.kitchen_table(mixed)
    assert table[0].endswith("| wall s (both ✓, 2-core CPU) | limits v / a (max) | arm state v / a (max) |")
    assert table[2].endswith("| 10.0 | – | – |")  # the GPU run's 1.0 s is not averaged in; no limits recorded
    commanded = {"position": 1.0, "velocity": 1.0, "acceleration": 0.9, "jerk": 0.5}
    split = dict(commanded, arm_velocity=0.8, arm_acceleration=1.5, finger_velocity=4.0, finger_acceleration=9.0)
    limited = [
        dict(runs[0], limits=dict(commanded, arm_velocity=9.0, arm_acceleration=20.0)),  # fingers read with the arm
        dict(runs[1], limits=split),
        dict(runs[2], limits=dict(split, arm_acceleration=0.7)),
    ]
    row = kitchen_report.kitchen_table(tables.Runs(limited))[2]
    assert row.endswith("| 1.00 / 0.90 | 0.80 / 1.50 (1/2 within) |")
    by_machine = "\n".join(kitchen_report.kitchen_machine_table(mixed))
    assert "| kitchen_microwave | Diff-Transfer (default) | NVIDIA H200 GPU | 3 | 1 | 1 | 1.0 |" in by_machine
    assert kitchen_report.kitchen_machine_table(r) == []  # one machine: no table
    missed = "\n".join(report.failures(tables.Runs(runs)))  # a kitchen task has no paper label: its name
    assert "Failed runs of Diff-Transfer (default) (1):" in missed and "- Kitchen Microwave t03 seed 0:" in missed
    named = kitchen_report.benchmark_failures(r)
    assert named[0] == "Runs the benchmark's judge fails (2):" and len([x for x in named if x.startswith("- ")]) == 2
    assert "kitchen_microwave t01 Diff-Transfer (default) seed 0" in named[2] and named[2].endswith("by hand meshes")
    runs[2]["judge_chain"]["benchmark"]["touched"] = ["lightswitchroot", "knob 3"]
    named = kitchen_report.benchmark_failures(tables.Runs(runs))
    assert named[2].endswith("by hand meshes")  # recorded before the struck bodies: nothing claimed
    assert named[3].endswith("by hand meshes; in the benchmark's replay the robot strikes `lightswitchroot`, `knob 3`")
    old = run("t04", True, True, True, True, True, True, False, False)
    del old["judge_chain"]["true shapes"]
    assert kitchen_report.benchmark_failures(tables.Runs([old]))[2].endswith(
        "by every contact (or true shapes: not measured then)"
    )
    older = run("t05", True, True, True, False, False, False, False, False)
    del older["judge_chain"]["solver iterations"]  # one stage undid the step and the iterations
    assert kitchen_report.benchmark_failures(tables.Runs([older]))[2].endswith(
        "by benchmark step (or solver iterations: not measured then)"
    )


def test_a_slice_of_the_protocol_renders_the_committed_tables_against_the_whole_plan(monkeypatch, tmp_path) -> None:
    runs_file = tmp_path / "results" / "paper_runs.jsonl"
    runs_file.parent.mkdir()
    runs_file.write_text((FIXTURES / "report_runs.jsonl").read_text())
    (tmp_path / "docs").mkdir()
    (tmp_path / "README.md").write_text("<!-- protocol:summary -->\n<!-- /protocol:summary -->\n")
    monkeypatch.setattr(protocol, "RUNS_FILE", runs_file)
    monkeypatch.setattr(protocol, "REPO", tmp_path)
    planned = 2 * (protocol.N_TARGETS + 1) * protocol.SEEDS
    protocol.bench_paper(
        protocol.Slice(["open_door", "open_drawer"], ["diff-transfer"], out=runs_file, n_targets=1, seeds=1),
        render_only=True,
    )
    assert f"| 5/5 | 5 / {planned} (partial) |" in (tmp_path / "README.md").read_text()
    assert f"5 / {planned} (partial)" in (runs_file.parent / "README.md").read_text()
    other = tmp_path / "mine" / "runs.jsonl"
    other.parent.mkdir()
    other.write_text(runs_file.read_text())
    protocol.bench_paper(
        protocol.Slice(["open_door"], ["diff-transfer"], out=other, n_targets=1, seeds=2), render_only=True
    )
    assert "| 5/5 | 5 / 8 (partial) |" in (other.parent / "README.md").read_text()


def test_the_limits_column_is_the_runs_largest_ratios_and_unknown_before_the_limits() -> None:
    def run(v: float, a: float) -> dict:
        return {"limits": {"position": 0.5, "velocity": v, "acceleration": a, "jerk": 0.1}}

    assert tables.limits_cell([run(0.4, 0.9), run(0.95, 0.3)]) == "0.95 / 0.90"
    assert tables.limits_cell([run(0.4, 0.9), {"success": True}]) == "–"  # a run from before the limits


def test_the_shape_rows_count_the_target_shapes_replays() -> None:
    """Shape runs get their own rows (successes, targets, N̄ over successes, wall per solved run
    with failures' time counted) and leave the paper's tables alone; no shape runs, no section."""
    runs = protocol.read_runs(FIXTURES / "report_runs.jsonl")
    base = runs[0]

    def run(target: str, method: str, ok: bool, n: int, wall: float) -> dict:
        return dict(base, task="open_drawer_handle", method=method, target=target, success=ok, iterations=n) | {
            "wall_s": wall
        }

    shaped = [
        run("t00", "diff-transfer", True, 4, 2.0),
        run("hard", "diff-transfer", True, 8, 4.0),
        run("t00", "direct", False, 60, 9.0),
        run("hard", "direct", True, 10, 3.0),
    ]
    text = report.render([*runs, *shaped], n_targets=1, seeds=2)
    cpu, limits = tables.machine_label(base), tables.limits_cell([base])
    assert "## Object shape transfer" in text
    assert f"| open_drawer_handle | Diff-Transfer (default) | 2/2 | 2 | 6.0 | 3.0 | {limits} |" in text
    assert f"| open_drawer_handle | Direct Transfer | 1/2 | 2 | 10.0 | 12.0 | {limits} |" in text
    assert f"wall s per solved run ({cpu})" in text
    assert report.render(runs, n_targets=1, seeds=2) == (FIXTURES / "report_expected.md").read_text()
    filled = report.fill_readme("<!-- protocol:shape -->\nold\n<!-- /protocol:shape -->\n", [*runs, *shaped])
    assert "old" not in filled and "| open_drawer_handle | Direct Transfer | 1/2 |" in filled


def test_the_shape_rows_count_successes_and_time_per_solved_run() -> None:
    base = protocol.read_runs(FIXTURES / "report_runs.jsonl")[0]
    shaped = [
        dict(base, task="open_drawer_handle", method="diff-transfer", target="t00", success=True, wall_s=4.0),
        dict(base, task="open_drawer_handle", method="diff-transfer", target="t01", success=False, wall_s=2.0),
        dict(base, task="open_drawer_handle_pose", method="cem", target="t00", success=False, wall_s=1.0),
    ]
    rows = "\n".join(shape_report.shape_table(tables.Runs(shaped)))
    assert f"| open_drawer_handle | Diff-Transfer (default) | 1/2 | 2 | {base['iterations']:.1f} | 6.0 |" in rows
    assert "| open_drawer_handle_pose | CEM | 0/1 | 1 | – | – |" in rows
    assert shape_report.shape_table(tables.Runs([base])) == []
    assert shape_report.shape_section(tables.Runs(shaped))[0] == "## Object shape transfer"
