"""The Q landscape of a run (the paper's figure): its fine-tuned Q over translation × orientation
between Δs_target and Δs_source, with the path it took.

Q is rebuilt from the result bag alone (``path_search.rebuild_q``): the run's hyper-parameters
(the summary's params_yaml), its seed, and the search's attempts in order (the hops whose
q_value is finite: the default method's probe and every run's final refinement at the target
are not Q's, and carry NaN). Each grid point is Δs_target + u·(translation of Δs_source -
Δs_target) + v·(rotation of it), so, as in the paper, the origin is Δs_target and (1, 1) is
Δs_source; sub-tasks are projected onto the plane the same way. Drawn with matplotlib's Agg
backend.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402

from ros_difftransfer.bags import TOPIC_SOURCE_ACTIONS, BagError, read_actions, read_hops, read_summary  # noqa: E402
from ros_difftransfer.bags.records import HopRecord, SummaryRecord  # noqa: E402
from ros_difftransfer.search.config import PathSearchConfig  # noqa: E402
from ros_difftransfer.search.path_search import rebuild_q, subtask_bounds
from ros_difftransfer.search.q_network import QPlanner  # noqa: E402
from ros_difftransfer.tasks import DEG, get_task  # noqa: E402

#: The registered methods whose runs have a Q-network (Algorithm 2's path search).
Q_METHODS = ("diff-transfer", "diff-transfer-paper", "lambda0")


@dataclass(frozen=True)
class Landscape:
    """Q on a grid of the (translation, orientation) plane and the run's sub-tasks projected on it.

    `u` (nu,), `v` (nv,): the grid's fractions of the source - target translation and rotation;
    `q` (nv, nu): Q's estimated loss -r there; `accepted` and `rejected` (n, 2): the attempts'
    (u, v), `path` the accepted ones from the source on; `spans`: the length of each axis's
    unit (metres, radians); `directions`: the unit vectors (3,) they run along."""

    u: np.ndarray
    v: np.ndarray
    q: np.ndarray
    path: np.ndarray
    rejected: np.ndarray
    spans: tuple[float, float]
    directions: tuple[np.ndarray, np.ndarray]
    planner: QPlanner
    summary: SummaryRecord


def q_hops(hops: list[HopRecord]) -> list[HopRecord]:
    """The attempts that Q saw, in order: those Q ranked (finite q_value)."""
    return [h for h in hops if math.isfinite(h.q_value)]


def run_config(summary: SummaryRecord) -> PathSearchConfig:
    """The run's PathSearchConfig from its summary's params_yaml (keys of other methods ignored)."""
    values = yaml.safe_load(summary.params_yaml) or {}
    known = {f.name for f in dataclasses.fields(PathSearchConfig)}
    return PathSearchConfig(**{k: v for k, v in values.items() if k in known})


def _axis(diff: np.ndarray, fallback: int, span: float) -> tuple[np.ndarray, float]:
    """The unit direction and length of one axis: along `diff`, or along the `fallback` dimension
    with length `span` where source and target do not differ in this part of Δs."""
    norm = float(np.linalg.norm(diff))
    if norm > 1e-9:
        return diff / norm, norm
    unit = np.zeros(3)
    unit[fallback] = 1.0
    return unit, span


def rebuild_from_bag(bag: str | Path) -> tuple[QPlanner, np.ndarray, np.ndarray, SummaryRecord, list[HopRecord]]:
    """Q as the bag's run ended with it, its Δs_source and Δs_target, summary and hops.

    A ValueError names the problem when the bag is not a result bag of a Q-guided run."""
    summary = read_summary(bag)
    if summary is None:
        raise ValueError(f"{bag} has no summary: the landscape needs a result bag of a transfer")
    if summary.method not in Q_METHODS:
        raise ValueError(
            f"{bag} is a run of method {summary.method!r}, which has no Q-network: the landscape needs "
            f"a run of {', '.join(Q_METHODS)}"
        )
    try:
        source = read_actions(bag, TOPIC_SOURCE_ACTIONS)
    except BagError:
        raise ValueError(
            f"{bag} holds no source actions: the landscape takes a result bag (a transfer's), not a demonstration"
        ) from None
    task = get_task(summary.task)
    target = np.asarray(summary.delta_target, float)
    config = run_config(summary)
    hops = read_hops(bag)
    planner = rebuild_q(
        target,
        subtask_bounds(task, source.delta, target),
        config,
        summary.seed,
        [(h.delta, h.loss) for h in q_hops(hops)],
    )
    return planner, np.asarray(source.delta, float), target, summary, hops


def landscape(bag: str | Path, resolution: int = 61) -> Landscape:
    """The Q landscape of a result bag on a `resolution` × `resolution` grid (see the module)."""
    if resolution < 2:
        raise ValueError(f"the landscape's grid needs a resolution >= 2, got {resolution}")
    planner, source, target, summary, hops = rebuild_from_bag(bag)
    scale = np.asarray(planner.scale)
    t_dir, t_span = _axis(source[:3] - target[:3], 0, float(scale[0]))
    r_dir, r_span = _axis(source[3:] - target[3:], 2, float(scale[5]))

    def project(d: np.ndarray) -> np.ndarray:
        rel = np.asarray(d, float) - target
        return np.array([rel[:3] @ t_dir / t_span, rel[3:] @ r_dir / r_span])

    accepted = [source] + [h.delta for h in q_hops(hops) if h.accepted]
    path = np.array([project(d) for d in accepted])
    rejected = np.array([project(h.delta) for h in q_hops(hops) if not h.accepted]).reshape(-1, 2)
    every = np.vstack([path, rejected, [[0.0, 0.0], [1.0, 1.0]]])
    lo, hi = every.min(axis=0), every.max(axis=0)
    pad = 0.05 * np.maximum(hi - lo, 1e-9)
    u = np.linspace(lo[0] - pad[0], hi[0] + pad[0], resolution)
    v = np.linspace(lo[1] - pad[1], hi[1] + pad[1], resolution)
    uu, vv = np.meshgrid(u, v)
    points = np.repeat(target[None], uu.size, axis=0)
    points[:, :3] += (uu.reshape(-1, 1) * t_span) * t_dir
    points[:, 3:] += (vv.reshape(-1, 1) * r_span) * r_dir
    q = planner.estimate(points).reshape(uu.shape)
    return Landscape(
        u=u,
        v=v,
        q=q,
        path=path,
        rejected=rejected,
        spans=(t_span, r_span),
        directions=(t_dir, r_dir),
        planner=planner,
        summary=summary,
    )


def default_landscape_path(bag: str | Path) -> Path:
    """Where `plot landscape BAG` writes without --out: next to the bag, `<bag>_landscape.png`."""
    bag = Path(bag)
    return bag.with_name(bag.name.removesuffix(".mcap") + "_landscape.png")


def plot_landscape(bag: str | Path, out: str | Path | None = None, *, resolution: int = 61, dpi: int = 100) -> Path:
    """Write the Q landscape of a result bag as a PNG (default :func:`default_landscape_path`)."""
    out = default_landscape_path(bag) if out is None else Path(out)
    if out.suffix.lower() != ".png":
        raise ValueError(f"cannot write {out}: a landscape is a .png")
    land = landscape(bag, resolution)
    s = land.summary
    fig, ax = plt.subplots(figsize=(7.2, 5.8), dpi=dpi)
    mesh = ax.pcolormesh(land.u, land.v, land.q, shading="auto", cmap="viridis")
    ax.contour(land.u, land.v, land.q, levels=12, colors="white", linewidths=0.5, alpha=0.5)
    fig.colorbar(mesh, ax=ax, label="Q: estimated loss −r(Δs) (lower is better)")
    iv, iu = np.unravel_index(int(np.argmin(land.q)), land.q.shape)
    ax.scatter(
        land.u[iu],
        land.v[iv],
        marker="v",
        s=80,
        color="#e9c46a",
        edgecolor="black",
        zorder=5,
        label="grid minimum of Q",
    )
    ax.plot(
        land.path[:, 0],
        land.path[:, 1],
        "-o",
        color="white",
        mec="black",
        ms=5,
        lw=1.5,
        zorder=4,
        label="accepted sub-tasks (projected)",
    )
    if len(land.rejected):
        at_target = int(np.sum(np.all(np.abs(land.rejected) < 1e-9, axis=1)))
        ax.scatter(
            land.rejected[:, 0],
            land.rejected[:, 1],
            marker="x",
            color="#e63946",
            s=60,
            lw=2,
            zorder=7,
            label=f"rejected sub-tasks ({len(land.rejected)}, {at_target} at Δs_target)",
        )
    ax.scatter(1.0, 1.0, marker="o", s=110, facecolor="white", edgecolor="black", zorder=6, label="Δs_source")
    ax.scatter(0.0, 0.0, marker="*", s=260, color="#f4a261", edgecolor="black", zorder=6, label="Δs_target")
    t_span, r_span = land.spans
    ax.set(
        xlabel=f"translation: fraction of Δs_source − Δs_target ({100 * t_span:.1f} cm)",
        ylabel=f"orientation: fraction of Δs_source − Δs_target ({r_span / DEG:.1f}°)",
    )
    unit = "°" if s.distance_unit == "deg" else " m"
    ax.set_title(
        f"{s.task}: Q at the end of {s.method} seed {s.seed} "
        f"({'success' if s.success else 'failure'}, d = {s.distance:.3g}{unit}, N = {s.iterations})",
        fontsize=10,
    )
    ax.legend(loc="best", fontsize=8, framealpha=0.8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out
