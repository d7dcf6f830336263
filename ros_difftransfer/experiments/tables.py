"""The cells and tables every section of the protocol's report is made of (population σ; "–" where
no run is), and the protocol's runs indexed by task and method."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from ros_difftransfer.methods import METHODS
from ros_difftransfer.tasks import PAPER_TASKS

Run = dict[str, Any]


#: How the tables name a method: the registry's label.
LABEL = {m.name: m.label for m in METHODS}


#: The methods whose result does not depend on the seed (the protocol runs them once).
DETERMINISTIC = frozenset(m.name for m in METHODS if not m.stochastic)


def mean_sd(values: Sequence[float], digits: int = 1) -> str:
    """``mean ± σ`` of `values` (– when empty)."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], float)
    if v.size == 0:
        return "–"
    return f"{v.mean():.{digits}f} ± {v.std():.{digits}f}"


def distance_cell(values: Sequence[float], unit: str) -> str:
    v = np.asarray([x for x in values if math.isfinite(x)], float)
    if v.size == 0:
        return "–"
    digits = 2 if unit == "deg" else 4
    return f"{v.mean():.{digits}f} ± {v.std():.{digits}f} {'°' if unit == 'deg' else 'm'}"


def mean_cell(values: Iterable[float], fmt: str = "{:.1f}") -> str:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return fmt.format(float(np.mean(v))) if v else "–"


def limits_cell(runs: Iterable[Run]) -> str:
    """The largest velocity / acceleration ratio to the robot's limits of the runs' commanded
    motions (1: at the limit); "–" where a run recorded none (it ran before the limits)."""
    ratios = [r.get("limits") for r in runs]
    if not ratios or any(not x for x in ratios):
        return "–"
    return f"{max(x['velocity'] for x in ratios):.2f} / {max(x['acceleration'] for x in ratios):.2f}"


def arm_state_cell(runs: Iterable[Run]) -> str:
    """The largest velocity / acceleration ratio of the simulated arm's joints (the C replay's,
    per control step) over the runs, and how many kept both within the limits; "–" without runs
    that recorded it."""
    ratios = [x for x in (r.get("limits") or {} for r in runs) if "arm_velocity" in x]
    if not ratios:
        return "–"
    inside = sum(x["arm_velocity"] <= 1.0 + 1e-6 and x["arm_acceleration"] <= 1.0 + 1e-6 for x in ratios)
    v, a = max(x["arm_velocity"] for x in ratios), max(x["arm_acceleration"] for x in ratios)
    return f"{v:.2f} / {a:.2f} ({inside}/{len(ratios)} within)"


def tick(ok: bool) -> str:
    return "✓" if ok else "×"


def sim_steps(r: Run) -> int:
    return int(r["cost"]["forward_steps"]) + int(r["cost"]["backward_steps"])


class Runs:
    """The runs of a protocol, indexed by task and method."""

    def __init__(self, runs: Iterable[Run]) -> None:
        self.all = list(runs)
        self.by: dict[tuple[str, str], list[Run]] = defaultdict(list)
        for r in self.all:
            self.by[r["task"], r["method"]].append(r)
        self.tasks = [t for t in PAPER_TASKS if any(r["task"] == t for r in self.all)]

    def get(self, task: str, method: str, where: Callable[[Run], bool] | None = None) -> list[Run]:
        return [r for r in self.by.get((task, method), []) if where is None or where(r)]

    def unit(self, task: str) -> str:
        return next((r["distance_unit"] for r in self.all if r["task"] == task), "deg")

    def zero_gradient_targets(self, task: str) -> set[str]:
        """Targets where Direct Transfer's first gradient is exactly zero (the source never touches
        the moved object): it stops at its first iteration."""
        return {
            r["target"] for r in self.get(task, "direct") if r["reason"] == "zero gradient" and r["iterations"] <= 1
        }


def row_stats(runs: list[Run], unit: str) -> list[str]:
    ok = [r for r in runs if r["success"]]
    if not runs:
        return ["–"] * 5
    n_ok = [r["iterations"] for r in ok]
    return [
        f"{len(ok)}/{len(runs)}",
        mean_sd(n_ok),
        distance_cell([r["distance"] for r in ok], unit),
        mean_sd([r["iterations"] for r in runs]),
        distance_cell([r["distance"] for r in runs], unit),
    ]


def rule(columns: int) -> str:
    """The line under a Markdown table's head: one ``---`` a column."""
    return "|" + "|".join(" --- " for _ in range(columns)) + "|"


def table(head: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    """A Markdown table of `rows` under the columns `head`, and the blank line after it."""
    out = ["| " + " | ".join(head) + " |", rule(len(head))]
    out += ["| " + " | ".join(row) + " |" for row in rows]
    return out + [""]


STATS_HEAD = ["success", "N̄ ± σ (successes)", "d̄ ± σ (successes)", "N̄ ± σ (all runs)", "d̄ ± σ (all runs)"]


def machines(runs: Runs) -> list[str]:
    seen: dict[tuple[Any, ...], int] = defaultdict(int)
    for r in runs.all:
        m = r.get("machine", {})
        seen[
            m.get("host"),
            m.get("cpu", "CPU not recorded"),
            m.get("cpus"),
            m.get("backend"),
            m.get("device"),
            m.get("jax"),
        ] += 1
    commits = sorted({r.get("commit", "unknown") for r in runs.all})
    dates = sorted(r.get("date", "") for r in runs.all)
    lines = ["Machines (host, CPU, cores, JAX backend, device, jax; runs):", ""]
    lines += [
        f"- {h}, {cpu}, {c} cores, {b}, {d}, jax {j}: {n} runs"
        for (h, cpu, c, b, d, j), n in sorted(seen.items(), key=str)
    ]
    lines += [
        "",
        f"Commits: {', '.join(commits)}. Runs from {dates[0] if dates else '–'} to "
        f"{dates[-1] if dates else '–'}; {sum(r['wall_s'] for r in runs.all) / 3600:.1f} h of runs in all.",
        "",
    ]
    return lines


def machine_label(r: Run) -> str:
    """The machine a run ran on, in a few words: its GPU, or its CPU's core count."""
    m = r.get("machine", {})
    if m.get("backend") == "gpu":
        return f"{m.get('device', 'unknown')} GPU"
    return f"{m.get('cpus', '?')}-core CPU"


def main_machine(runs: Iterable[Run]) -> str:
    """The machine most of `runs` ran on: wall times are compared on it alone."""
    counts: dict[str, int] = defaultdict(int)
    for r in runs:
        counts[machine_label(r)] += 1
    return max(sorted(counts), key=counts.__getitem__) if counts else "–"


def per_solved(rs: Sequence[Run], digits: int = 2) -> str:
    """All the runs' wall time over their successes, in seconds ("–" without a success)."""
    solved = sum(bool(r["success"]) for r in rs)
    return f"{sum(r['wall_s'] for r in rs) / solved:.{digits}f}" if solved else "–"
