"""What every benchmark's results file holds (its rows, the machine and commit they were measured on)
and its page's first words."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from ros_difftransfer.experiments.protocol import commit
from ros_difftransfer.experiments.tables import rule
from ros_difftransfer.sim.machine import machine
from ros_difftransfer.tasks import DEG

SMALL_DELTA = (0.03, -0.03, 0.0, 0.0, 0.0, 10 * DEG)


def write_rows(rows: list[dict[str, Any]], out: Path, stem: str, markdown: Any) -> Path:
    """A benchmark's rows as ``out``/<stem>.json (with the machine, commit and load average they were
    measured under) and the page ``markdown(info)`` as <stem>.md; the JSON's path. `stem` may name
    the machine's JAX backend as ``{backend}``."""

    info = {"machine": machine(), "commit": commit(), "load_average": list(os.getloadavg()), "rows": rows}
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{stem.format(backend=info['machine']['backend'])}.json"
    path.write_text(json.dumps(info, indent=1) + "\n")
    path.with_suffix(".md").write_text(markdown(info))
    return path


def page_head(info: dict[str, Any], note: str, head: str) -> list[str]:
    """A results page's first lines: `measured_on` and its `note`, a blank line, then its table's
    head (see :func:`head_lines`)."""
    return [measured_on(info) + note, "", *head_lines(head)]


def head_lines(head: str) -> list[str]:
    """A Markdown table's head: its line of columns `head` ("| a | b |") and the rule under it."""
    return [head, rule(head.count(" | ") + 1)]


def measured_on(info: dict[str, Any]) -> str:
    """A results page's first words: the machine, the commit and the load it was measured under."""
    m = info["machine"]
    return (
        f"Measured on {m['host']} ({m['cpus']} cores, {m['backend']}, jax {m['jax']}), commit {info['commit']}, "
        f"load average {', '.join(f'{v:.1f}' for v in info['load_average'])} at the end"
    )
