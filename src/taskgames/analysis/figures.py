"""The paper's Figs. 5, 6, 7, 9 and 10 from our data, one function each, returning a Figure.

Figures are built on ``matplotlib.figure.Figure`` directly (no pyplot state, so no GUI backend
and nothing left open); ``fig.savefig`` renders with Agg. Conditions without data are drawn
empty rather than dropped, so the axes always match the paper's.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the 3-D projection)

from taskgames.analysis.cluster import ClusterResult
from taskgames.analysis.findings import AMOUNT, NO_SPILL, TARGET_PARTICLES
from taskgames.analysis.stats import condition_summary, spill_table
from taskgames.analysis.table import Columns, select

__all__ = [
    "fig5_trajectories",
    "fig6_spills",
    "fig7_height_angle_by_viscosity",
    "fig9_amount_and_duration",
    "fig10_height_angle_by_fill",
    "VISCOSITY_LEVELS",
    "CONTAINERS",
    "FILL_LEVELS",
]

VISCOSITY_LEVELS = tuple(range(1, 9))
CONTAINERS = ("mug", "bottle")
FILL_LEVELS = (1, 2, 3, 4)
_CONTAINER_COLOURS = {"mug": "tab:blue", "bottle": "tab:orange"}


def _no_data(ax, text: str = "no data") -> None:
    if ax.name == "3d":
        ax.text2D(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="0.4")
    else:
        ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="0.4")


def _levels(cols: Columns) -> list[int]:
    present = {int(v) for v in cols["viscosity"] if np.isfinite(v)}
    return sorted(set(VISCOSITY_LEVELS) | present)


def fig5_trajectories(trajectories, result: ClusterResult | None = None, *,
                      what: str = "while in contact with the hand") -> Figure:
    """Fig. 5: raw (left) and clustered, DTW-aligned (right) 3-D trajectories of the held mug.

    Parameters
    ----------
    trajectories : list of ndarray, each shape (n_i, 3)
        Resampled positions (see `taskgames.analysis.dtw.resample_segments`).
    result : ClusterResult or None
        From `cluster_trajectories(trajectories)`; its aligned trajectories are drawn coloured
        by cluster, with each cluster's point-wise mean as a thick line. None: right panel empty.
    what : str
        How the segments were selected, for the title.
    """
    fig = Figure(figsize=(11, 5), layout="constrained")
    left = fig.add_subplot(1, 2, 1, projection="3d")
    right = fig.add_subplot(1, 2, 2, projection="3d")
    left.set_title("raw trajectories")
    for t in trajectories:
        t = np.asarray(t)
        left.plot(t[:, 0], t[:, 1], t[:, 2], color="0.35", lw=0.8, alpha=0.7)
    if not len(trajectories):
        _no_data(left, "no segments selected")
    if result is None or not result.aligned:
        right.set_title("clustered (not computed)")
        _no_data(right, "no clustering")
    else:
        colours = [f"C{c % 10}" for c in range(result.k)]
        for a, lab in zip(result.aligned, result.labels, strict=True):
            right.plot(a[:, 0], a[:, 1], a[:, 2], color=colours[lab], lw=0.8, alpha=0.5)
        for c, cen in enumerate(result.centroids):
            n_c = int(np.count_nonzero(result.labels == c))
            right.plot(cen[:, 0], cen[:, 1], cen[:, 2], color=colours[c], lw=3,
                       label=f"cluster {c + 1} (n={n_c})")
        right.legend(loc="upper left", fontsize=8)
        right.set_title(f"clustered after DTW alignment (k={result.k})")
    for ax in (left, right):
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
    fig.suptitle(f"Fig. 5 - mug trajectories {what}")
    return fig


def fig6_spills(cols: Columns) -> Figure:
    """Fig. 6: number of pour-no-spill games with spilled particles per damping level."""
    ns = select(cols, cols["game"] == NO_SPILL)
    rows = {r["viscosity"]: r for r in spill_table(ns)}
    levels = _levels(ns)
    counts = [rows[lv]["games_with_spill"] if lv in rows else 0 for lv in levels]
    totals = [rows[lv]["games"] if lv in rows else 0 for lv in levels]
    fig = Figure(figsize=(6, 4), layout="constrained")
    ax = fig.add_subplot()
    bars = ax.bar(levels, counts, color="tab:red", width=0.7)
    for b, n in zip(bars, totals, strict=True):
        ax.annotate(f"of {n}", (b.get_x() + b.get_width() / 2, b.get_height()),
                    ha="center", va="bottom", fontsize=8)
    ax.set_xticks(levels)
    ax.set_xlabel("damping level (viscosity, 1 = most fluid)")
    ax.set_ylabel("games with spilled particles")
    ax.set_ylim(0, max(totals + [1]) * 1.15)
    if not ns["game"].size:
        _no_data(ax, "no pour-no-spill games")
    fig.suptitle("Fig. 6 - games with spilled particles per damping level")
    return fig


def _box_by_level(ax, ns: Columns, col: str, levels: list[int], ylabel: str) -> None:
    data, pos = [], []
    for lv in levels:
        v = ns[col][ns["viscosity"] == lv]
        v = v[np.isfinite(v)]
        if v.size:
            data.append(v)
            pos.append(lv)
    if data:
        ax.boxplot(data, positions=pos, widths=0.6, showmeans=True, manage_ticks=False)
    else:
        _no_data(ax)
    ax.set_xticks(levels)
    ax.set_xlim(min(levels) - 0.7, max(levels) + 0.7)
    ax.set_xlabel("damping level (viscosity)")
    ax.set_ylabel(ylabel)


def fig7_height_angle_by_viscosity(cols: Columns) -> Figure:
    """Fig. 7: per damping level, the mean container height (left) and tilt angle (right)
    while tilted above the maker, one box per level over its games (triangle = mean)."""
    ns = select(cols, cols["game"] == NO_SPILL)
    levels = _levels(ns)
    fig = Figure(figsize=(11, 4), layout="constrained")
    a1, a2 = fig.subplots(1, 2)
    _box_by_level(a1, ns, "pour_height_mean", levels, "height above the maker (m)")
    _box_by_level(a2, ns, "pour_angle_mean", levels, "tilt angle (deg)")
    a1.set_title("height of the container")
    a2.set_title("angle of the container")
    fig.suptitle("Fig. 7 - height and angle while pouring, per damping level")
    return fig


def _grouped_bars(ax, am: Columns, col: str, ylabel: str) -> int:
    """Mean ± sd of `col` per fill level, one bar per container; returns the number of bars."""
    width = 0.38
    n_bars = 0
    for i, cont in enumerate(CONTAINERS):
        rows = {r["fill_level"]: r
                for r in condition_summary(select(am, am["container"] == cont), col, "fill_level")}
        means = [rows[f]["mean"] if f in rows else np.nan for f in FILL_LEVELS]
        sds = [rows[f]["sd"] if f in rows else np.nan for f in FILL_LEVELS]
        x = np.array(FILL_LEVELS, dtype=float) + (i - 0.5) * width
        ax.bar(x, np.nan_to_num(means), width=width, color=_CONTAINER_COLOURS[cont], label=cont)
        ok = np.isfinite(means) & np.isfinite(sds)  # no whisker where there is no spread
        if ok.any():
            ax.errorbar(x[ok], np.asarray(means)[ok], yerr=np.asarray(sds)[ok], fmt="none",
                        ecolor="k", capsize=3, lw=1)
        n_bars += len(FILL_LEVELS)
    ax.set_xticks(FILL_LEVELS)
    ax.set_xlabel("fill level (1 = target amount)")
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)
    if not am["game"].size:
        _no_data(ax, "no pour-amount games")
    return n_bars


def fig9_amount_and_duration(cols: Columns) -> Figure:
    """Fig. 9: particles on the maker (left, dashed line = target) and tilt duration (right)
    per container and fill level (bar = mean, whisker = sd)."""
    am = select(cols, cols["game"] == AMOUNT)
    fig = Figure(figsize=(11, 4), layout="constrained")
    a1, a2 = fig.subplots(1, 2)
    _grouped_bars(a1, am, "on_maker", "particles on the pancake maker")
    a1.axhline(TARGET_PARTICLES, color="k", ls="--", lw=1)
    _grouped_bars(a2, am, "tilt_duration", "tilt duration (s)")
    a1.set_title("amount poured")
    a2.set_title("duration of tilting")
    fig.suptitle("Fig. 9 - amount and duration per container and fill level")
    return fig


def fig10_height_angle_by_fill(cols: Columns) -> Figure:
    """Fig. 10: height (left) and tilt angle (right) while pouring, per container and fill level."""
    am = select(cols, cols["game"] == AMOUNT)
    fig = Figure(figsize=(11, 4), layout="constrained")
    a1, a2 = fig.subplots(1, 2)
    _grouped_bars(a1, am, "pour_height_mean", "height above the maker (m)")
    _grouped_bars(a2, am, "pour_angle_mean", "tilt angle (deg)")
    a1.set_title("height of the container")
    a2.set_title("angle of the container")
    fig.suptitle("Fig. 10 - height and angle per container and fill level")
    return fig
