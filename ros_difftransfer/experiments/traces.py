"""Re-runs of recorded kitchen runs whose judge chain predates today's (`bench paper --retrace`):
the same job again, its chain with the bodies the robot struck, and whether it reproduced the record."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ros_difftransfer.engine.judge import CHAIN
from ros_difftransfer.experiments.protocol import Job, commit, held_out_targets, run_job
from ros_difftransfer.experiments.records import RUNS_FILE, TRACES_FILE, deciding, read_runs, run_key
from ros_difftransfer.tasks import get_task


def _whole_chain(chain: dict[str, Any] | None) -> bool:
    """Whether a recorded judge chain has every stage of today's and the struck bodies."""

    return bool(chain) and all(stage in chain for stage in CHAIN) and "touched" in chain["benchmark"]


def _untraced(r: dict[str, Any], decided_by: Sequence[str]) -> bool:
    return bool(r.get("judge_chain")) and not _whole_chain(r["judge_chain"]) and deciding(r) in decided_by


def retrace(
    tasks: Sequence[str],
    methods: Sequence[str],
    *,
    out: Path = RUNS_FILE,
    traces: Path | None = None,
    decided_by: Sequence[str] = ("every contact", "other joints"),
    echo: Any = None,
) -> int:
    """Run again, one at a time, every recorded kitchen run of `tasks` and `methods` whose judges
    part by one of `decided_by` and whose chain predates today's (``touched``, the bodies the robot
    struck in each replay, or a stage of `judge.CHAIN`), and append each re-run to `traces` with
    whether it reproduced the record (same N and both verdicts); returns the re-runs made.
    `with_traces` folds the reproduced ones into the records. `traces` defaults to `TRACES_FILE`'s
    name beside `out`."""
    traces = traces or out.parent / TRACES_FILE.name
    say = echo or (lambda text: print(text, flush=True))
    done = {run_key(t) for t in read_runs(traces) if _whole_chain(t.get("judge_chain"))}
    todo = [
        r
        for r in read_runs(out)
        if r["task"] in tasks and r["method"] in methods and run_key(r) not in done and _untraced(r, decided_by)
    ]
    say(f"{len(todo)} kitchen runs to trace into {traces}")
    by_task = {name: {t.id: t for t in held_out_targets(get_task(name))} for name in tasks}
    revision = commit()
    traces.parent.mkdir(parents=True, exist_ok=True)
    made = 0
    with traces.open("a") as fh:
        for r in todo:
            target = by_task[r["task"]][r["target"]]
            records, errors = run_job(Job(target, (r["method"],), int(r["seed"])), revision)
            for e in errors:
                say(f"NOT TRACED: {e}")
            for t in records:
                same = (t["iterations"], t["success"], t.get("benchmark_success")) == (
                    r["iterations"],
                    r["success"],
                    r.get("benchmark_success"),
                )
                t["reproduced"] = same
                t["of"] = {k: r.get(k) for k in ("iterations", "success", "benchmark_success", "commit", "date")}
                fh.write(json.dumps(t) + "\n")
                fh.flush()
                made += 1
                struck = t["judge_chain"]["benchmark"]["touched"]
                say(
                    f"{t['task']} {t['target']} {t['method']} seed {t['seed']}: "
                    f"{'reproduced' if same else 'NOT reproduced'} (N {t['iterations']} against {r['iterations']}); "
                    f"the benchmark's replay strikes {', '.join(struck) or 'nothing'}"
                )
    return made
