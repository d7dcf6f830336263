"""``bench scale``'s page: its JSON record as Markdown."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ros_difftransfer.methods import DEFAULT_METHOD


def markdown(report: dict[str, Any]) -> str:
    """The report as markdown tables (the parts it holds)."""

    m = report["machine"]
    lines = [
        f"# bench scale: {report['task']}, method {report.get('method', DEFAULT_METHOD)}, {m['backend']} "
        f"({m['device']}), {m['cpus']} cores",
        "",
        f"{report['note']}",
        "",
        f"Commit {report['commit']}, {report['date']}, jax {m['jax']}, load average at start "
        f"{report['load_start']}, at end {report['load_end']}; {report['wall_s']:.0f} s in all"
        + (f" (this run: {', '.join(report['parts'])})" if report.get("parts") else "")
        + ".",
    ]
    if "rollouts" in report:
        o = report["rollouts"]
        lines += [
            "",
            "| one rollout | warm | cold |",
            "| --- | --- | --- |",
            f"| T = {report['T']} | {o['rollout_ms']} ms | {o['rollout_cold_s']} s |",
            "",
            "| R (batched rollouts) | s a call | rollouts/s | x one at a time | compile s |",
            "| --- | --- | --- | --- | --- |",
        ]
        for r in o["batches"]:
            lines.append(
                f"| {r['R']} | {r['call_s']} | {r['rollouts_per_s']} | {r['speedup_vs_one_at_a_time']} | "
                f"{r['compile_s']} |"
            )
    if "gradients" in report:
        g = report["gradients"]
        lines += [
            "",
            "| one value_and_grad | warm | cold |",
            "| --- | --- | --- |",
            f"| T = {report['T']} | {g['value_and_grad_ms']} ms | {g['value_and_grad_cold_s']} s |",
            "",
            "| B (vmapped value_and_grad) | s a call | gradients/s | x one at a time | compile s |",
            "| --- | --- | --- | --- | --- |",
        ]
        for r in g["batches"]:
            lines.append(
                f"| {r['B']} | {r['call_s']} | {r['gradients_per_s']} | {r['speedup_vs_one_at_a_time']} | "
                f"{r['compile_s']} |"
            )
        if g.get("capped"):
            lines += ["", g["capped"]]
    if "transfer" in report:
        w = report["transfer"]
        lines += [
            "",
            "| one whole transfer (hard target) | cold (cache off) | warm | N |",
            "| --- | --- | --- | --- |",
            f"| {report['task']} | {w['cold_s']} s | {w['warm_s']} s | {w['iterations']} |",
        ]
    if report.get("targets"):
        lines += [
            "",
            "| targets | sequential /min (measured on) | success | batched lockstep /min | success | x | "
            "batched hop rounds /min | x |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for r in report["targets"]:
            lock, hops = r.get("lockstep", {}), r.get("hops", {})
            lines.append(
                f"| {r['targets']} | {r['sequential_per_min']} ({r['sequential_measured_on']}) | "
                f"{r['sequential_success']} | {lock.get('per_min', '')} | {lock.get('success', '')} | "
                f"{lock.get('ratio_to_sequential', '')} | {hops.get('per_min', '')} | "
                f"{hops.get('ratio_to_sequential', '')} |"
            )
        spent = [r for r in report["targets"] if "sim_s" in r.get("lockstep", {})]
        if spent:
            lines += [
                "",
                "| targets | lockstep wall s | of it in simulator calls s | calls | rollout rows (padding) |",
                "| --- | --- | --- | --- | --- |",
            ]
            for r in spent:
                lock = r["lockstep"]
                lines.append(
                    f"| {r['targets']} | {lock['wall_s']} | {lock['sim_s']} | {lock['calls']} | "
                    f"{lock['rollout_rows']} ({lock['padded_rows']}) |"
                )
    return "\n".join(lines) + "\n"


def write_page(report: dict[str, Any], stem: Path) -> None:
    stem.with_suffix(".json").write_text(json.dumps(report, indent=1) + "\n")
    stem.with_suffix(".md").write_text(markdown(report))
