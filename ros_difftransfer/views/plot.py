"""A result bag as one PNG: what the object did, the path of sub-tasks, and what each hop cost.

Three panels: the object joint over time in the C-engine replays of the source and the final
actions at Δs_target, with the goal and its success band; the sub-tasks in task space (dx, dy,
with dyaw as arrows) from Δs_source to Δs_target, accepted and rejected; each hop's L_task and
iterations. Drawn with matplotlib's Agg backend, so no display is needed.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ros_difftransfer.bags import TOPIC_SOURCE_ACTIONS, BagError, read_actions, read_hops, read_summary  # noqa: E402
from ros_difftransfer.engine.replay import replay  # noqa: E402
from ros_difftransfer.tasks import DEG, get_task  # noqa: E402

_ACCEPTED, _REJECTED, _SOURCE, _FINAL, _GOAL = "#2a9d8f", "#e63946", "#8d99ae", "#1d3557", "#2a9d8f"


def default_plot_path(bag: str | Path) -> Path:
    """Where `plot BAG` writes without --out: next to the bag, `<bag>_plot.png`."""
    bag = Path(bag)
    return bag.with_name(bag.name.removesuffix(".mcap") + "_plot.png")


def plot_bag(bag: str | Path, out: str | Path | None = None, *, dpi: int = 100) -> Path:
    """Write the PNG of a result bag (default :func:`default_plot_path`) and return its path."""
    out = default_plot_path(bag) if out is None else Path(out)
    if out.suffix.lower() != ".png":
        raise ValueError(f"cannot write {out}: a plot is a .png")
    final = read_actions(bag)
    task = get_task(final.task)
    try:
        source = read_actions(bag, TOPIC_SOURCE_ACTIONS)
    except BagError:
        raise ValueError(
            f"{bag} holds no source actions: plot takes a result bag (a transfer's), not a demonstration"
        ) from None
    hops = read_hops(bag)
    summary = read_summary(bag)
    target = final.delta
    t = np.arange(1, final.steps + 1) * final.control_dt
    runs = [("source actions", source, _SOURCE, "--"), ("transferred actions", final, _FINAL, "-")]

    fig, (ax_q, ax_path, ax_hops) = plt.subplots(
        1, 3, figsize=(15, 4.4), dpi=dpi, gridspec_kw={"width_ratios": [1.2, 1.0, 1.0]}
    )
    unit = "°" if task.unit == "deg" else " m"
    for label, rec, color, style in runs:
        rep = replay(task, rec.actuator_targets, target, rec.initial_qpos, rec.initial_qvel)
        ax_q.plot(
            t[: len(rep.object_joint)],
            task.to_unit(rep.object_joint),
            style,
            color=color,
            lw=2,
            label=f"{label} (d {rep.distance:.3g}{unit})",
        )
    ax_q.axhline(task.goal, color=_GOAL, lw=1)
    ax_q.axhspan(
        task.goal - task.success_threshold,
        task.goal + task.success_threshold,
        color=_GOAL,
        alpha=0.15,
        label=f"goal ± {task.success_threshold:g}{unit}",
    )
    ax_q.set(
        xlabel="time [s]",
        ylabel=f"{task.object_joint} [{'deg' if task.unit == 'deg' else 'm'}]",
        title="object joint at Δs_target",
    )
    ax_q.legend(loc="best", fontsize=8)
    ax_q.grid(alpha=0.3)

    _path_panel(ax_path, source.delta, target, hops)
    _hops_panel(ax_hops, hops)

    title = task.name
    if summary is not None:
        title += (
            f": {summary.method} seed {summary.seed} — {'success' if summary.success else 'failure'}, "
            f"d = {summary.distance:.3g}{unit}, N = {summary.iterations}, {summary.subtasks} sub-tasks, "
            f"{summary.rejected} rejected"
        )
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def _path_panel(ax: plt.Axes, source: np.ndarray, target: np.ndarray, hops: list) -> None:
    """Sub-tasks in the (dx, dy) plane, in cm; dyaw as an arrow at each; accepted hops joined in order."""

    def xy(d: np.ndarray) -> tuple[float, float]:
        return 100 * float(d[0]), 100 * float(d[1])

    accepted = [source] + [h.delta for h in hops if h.accepted]
    rejected = [h.delta for h in hops if not h.accepted]
    pts = np.array([xy(d) for d in accepted])
    ax.plot(pts[:, 0], pts[:, 1], "-", color=_ACCEPTED, lw=1.5, alpha=0.8)
    ax.scatter(pts[1:, 0], pts[1:, 1], color=_ACCEPTED, s=30, zorder=3, label="accepted sub-task")
    if rejected:
        r = np.array([xy(d) for d in rejected])
        ax.scatter(r[:, 0], r[:, 1], marker="x", color=_REJECTED, s=40, zorder=6, label="rejected sub-task")
    ax.scatter(*xy(source), marker="o", s=90, facecolor="white", edgecolor="black", zorder=4, label="Δs_source")
    ax.scatter(*xy(target), marker="*", s=220, color="#f4a261", edgecolor="black", zorder=5, label="Δs_target")
    every = np.array([source, *[h.delta for h in hops], target])
    span = max(np.ptp(100 * every[:, 0]), np.ptp(100 * every[:, 1]), 1.0)
    length = 0.12 * span
    for d, color in [
        (source, "black"),
        (target, "black"),
        *[(h.delta, _ACCEPTED if h.accepted else _REJECTED) for h in hops],
    ]:
        x, y = xy(d)
        ax.annotate(
            "",
            xy=(x + length * np.cos(d[5]), y + length * np.sin(d[5])),
            xytext=(x, y),
            arrowprops={"arrowstyle": "->", "color": color, "lw": 1},
        )
    ax.set(xlabel="dx [cm]", ylabel="dy [cm]", title=f"sub-tasks (arrows: dyaw; target {float(target[5]) / DEG:+.0f}°)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)


def _hops_panel(ax: plt.Axes, hops: list) -> None:
    """Each hop's final L_task (bars, log scale) and iterations (line, right axis)."""
    index = np.arange(len(hops))
    loss = np.array([max(float(h.loss), 1e-12) for h in hops])
    colors = [_ACCEPTED if h.accepted else _REJECTED for h in hops]
    if len(hops):
        ax.bar(index, loss, color=colors, alpha=0.8)
        ax.set_yscale("log")
    ax.set(xlabel="hop", ylabel="L_task after the hop", title="per hop: loss (bars) and iterations")
    ax.grid(alpha=0.3, axis="y")
    twin = ax.twinx()
    twin.plot(index, [h.iterations for h in hops], "o-", color="black", lw=1, ms=4)
    twin.set_ylabel("iterations")
    twin.set_ylim(bottom=0)
