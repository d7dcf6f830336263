"""The protocol's run records: one JSON line per run in a results file, read by the protocol and the report."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ros_difftransfer.engine.judge import deciding_change

REPO = Path(__file__).resolve().parents[2]
RESULTS = REPO / "results"
#: The protocol's committed records (``difftransfer bench paper``).
RUNS_FILE = RESULTS / "paper_runs.jsonl"
#: Re-runs of kitchen runs recorded before their judge chain named the bodies the robot
#: struck (`protocol.retrace`): the same job again, its chain with ``touched``.
TRACES_FILE = RESULTS / "kitchen_traces.jsonl"


def deciding(record: dict[str, Any]) -> str | None:
    """The change that decides where a recorded kitchen run's judges part (None: they agree, or
    the run has no judge chain)."""
    chain = record.get("judge_chain")
    return deciding_change(chain, bool(record["success"])) if chain else None


def read_runs(path: Path) -> list[dict[str, Any]]:
    """The runs of a results file; a torn last line (a killed writer) is skipped."""
    if not path.exists():
        return []
    runs = []
    for line in path.read_text().splitlines():
        try:
            runs.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return runs


def run_key(r: dict[str, Any]) -> tuple[str, str, str, int]:
    return r["task"], r["target"], r["method"], int(r["seed"])


def with_traces(runs: list[dict[str, Any]], traces: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """`runs` with the judge chain of each reproduced trace (`retrace`) in place of its run's."""
    chains = {run_key(t): t["judge_chain"] for t in traces if t.get("reproduced")}
    return [
        {**r, "judge_chain": chains[run_key(r)]} if run_key(r) in chains and r.get("judge_chain") else r for r in runs
    ]
