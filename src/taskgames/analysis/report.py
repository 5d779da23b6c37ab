"""One self-contained HTML page that reproduces the paper's game experiments on our data.

Figures are embedded as base64 PNG; there are no external ``src``/``href`` references, so the
file can be mailed or opened offline.
"""

from __future__ import annotations

import base64
import html
import io
import logging
import math
from collections import Counter
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from taskgames.analysis.cluster import ClusterResult, cluster_trajectories
from taskgames.analysis.dtw import resample_segments
from taskgames.analysis.figures import (
    fig5_trajectories,
    fig6_spills,
    fig7_height_angle_by_viscosity,
    fig9_amount_and_duration,
    fig10_height_angle_by_fill,
)
from taskgames.analysis.findings import AMOUNT, NO_SPILL, Finding, evaluate_findings
from taskgames.analysis.stats import condition_summary, fmt_p, learning_trend, spill_table
from taskgames.analysis.table import Columns, as_columns, player_kind, select

__all__ = ["write_report", "figure_to_base64", "figure_html", "table_html", "data_origin"]

log = logging.getLogger(__name__)

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1100px;
margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.6em 0;font-size:.9em}
th,td{border:1px solid #ccc;padding:.25em .5em;text-align:left;vertical-align:top}
th{background:#f3f3f3}
td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
.v-holds{background:#d9f2d9}.v-not-significant{background:#fff3c4}
.v-does-not-hold{background:#f7d4d4}.v-cannot-test{background:#e6e6e6}
.origin{border-left:4px solid #c77;background:#fbf3f3;padding:.6em 1em}
pre{background:#f6f6f6;padding:.6em;overflow-x:auto;font-size:.85em;white-space:pre-wrap}
figure{margin:1em 0}figcaption{font-size:.9em;color:#444}img{max-width:100%}
"""


def figure_to_base64(fig, *, dpi: int = 100) -> str:
    """PNG bytes of a matplotlib Figure, base64-encoded (ASCII)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def figure_html(fig, caption: str, *, fig_id: str = "") -> str:
    """A ``<figure>`` with `fig` embedded as PNG, for an ``extra_sections`` entry."""
    return _figure(figure_to_base64(fig), caption, fig_id)


def table_html(rows: Sequence[Mapping], columns: Sequence[str] | None = None) -> str:
    """An HTML table of `rows` (dicts; floats shown with 3 significant digits), escaped."""
    return _table(rows, columns)


def _esc(x) -> str:
    return html.escape(str(x), quote=True)


def _cell(v) -> str:
    if isinstance(v, float):
        if math.isnan(v):
            return '<td class="num">–</td>'
        return f'<td class="num">{v:.3g}</td>'
    if isinstance(v, int | np.integer):
        return f'<td class="num">{int(v)}</td>'
    return f"<td>{_esc('–' if v is None else v)}</td>"


def _table(rows: Sequence[Mapping], columns: Sequence[str] | None = None) -> str:
    if not rows:
        return "<p><em>no data</em></p>"
    columns = list(columns or rows[0].keys())
    head = "".join(f"<th>{_esc(c)}</th>" for c in columns)
    body = "".join("<tr>" + "".join(_cell(r.get(c)) for c in columns) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def data_origin(cols: Columns, players: Mapping[str, str] | None = None) -> tuple[list[dict], str]:
    """Who played: rows per (game, player kind) and a one-paragraph statement for the report.

    The player of an episode comes from the table's ``player`` column if present, else from
    `players` (episode_id -> meta.json ``player``). ``scripted…``/``noisy…`` are simulated,
    ``web:…`` are people.
    """
    ids = cols["episode_id"].tolist()
    if "player" in cols:
        who = [None if p is None else str(p) for p in cols["player"].tolist()]
    else:
        players = players or {}
        who = [players.get(e) for e in ids]
    kinds = [player_kind(p) for p in who]
    games = cols["game"].tolist()
    counts: Counter = Counter(zip(games, kinds, strict=True))
    names: dict = {}
    for g, k, p in zip(games, kinds, who, strict=True):
        names.setdefault((g, k), set()).add(p or "?")
    rows = [
        {"game": g, "players": k, "episodes": n, "player ids": ", ".join(sorted(names[(g, k)])[:6])
         + (" …" if len(names[(g, k)]) > 6 else "")}
        for (g, k), n in sorted(counts.items(), key=lambda kv: (str(kv[0][0]), kv[0][1]))
    ]
    total = Counter(kinds)
    n = len(kinds)
    if n and total["simulated"] == n:
        text = (f"All {n} episodes were played by <b>simulated players</b> (scripted/noisy). "
                "Every trend below follows from the players' built-in model of how to pour, "
                "not from how people pour; it tests the pipeline, not the paper's hypotheses.")
    elif n and total["person"] == n:
        text = f"All {n} episodes were played by <b>people</b> through the web game."
    elif n:
        text = (f"Mixed data: {total['simulated']} episodes by <b>simulated players</b> "
                f"(their trends follow from the players' model), {total['person']} by "
                f"<b>people</b>, {total['unknown']} of unknown origin. The statistics pool them.")
    else:
        text = "No episodes."
    if n and total["unknown"] == n:
        text = (f"The origin of all {n} episodes is unknown (no player recorded); "
                "do not read the trends as human behaviour.")
    return rows, text


def _findings_table(findings: Sequence[Finding]) -> str:
    head = "<tr><th>figure</th><th>finding</th><th>paper</th><th>ours</th><th>verdict</th></tr>"
    body = "".join(
        f"<tr><td>{_esc(f.figure)}</td><td>{_esc(f.claim)}</td><td>{_esc(f.paper)}</td>"
        f"<td>{_esc(f.ours)}</td>"
        f'<td class="v-{f.verdict.replace(" ", "-")}"><b>{_esc(f.verdict)}</b></td></tr>'
        for f in findings
    )
    return f'<table class="findings"><thead>{head}</thead><tbody>{body}</tbody></table>'


def _figure(b64: str, caption: str, fig_id: str) -> str:
    id_attr = f' id="{_esc(fig_id)}"' if fig_id else ""
    return (f'<figure{id_attr}><img alt="{_esc(caption)}" src="data:image/png;base64,{b64}">'
            f"<figcaption>{_esc(caption)}</figcaption></figure>")


def _round(rows: list[dict]) -> list[dict]:
    return [{k: (round(v, 4) if isinstance(v, float) and not math.isnan(v) else v)
             for k, v in r.items()} for r in rows]


_NO_SPILL_VALUES = {
    "pour_height_mean": "height (m)", "pour_angle_mean": "angle (deg)",
    "tilt_duration": "tilt duration (s)", "spilled": "spilled particles",
    "on_maker": "on maker",
}
_AMOUNT_VALUES = {
    "on_maker": "on maker (target 20)", "tilt_duration": "tilt duration (s)",
    "pour_height_mean": "height (m)", "pour_angle_mean": "angle (deg)",
    "left_in_container": "left in container", "spilled": "spilled",
}


def _summary_table(cols: Columns, by: tuple[str, ...], values: Mapping[str, str]) -> str:
    """One row per condition, one "mean ± sd (n)" cell per value column."""
    per = {c: {tuple(r[b] for b in by): r for r in condition_summary(cols, c, by)}
           for c in values}
    keys = sorted({k for d in per.values() for k in d},
                  key=lambda k: tuple((x is None, str(x) if isinstance(x, str) else x or 0)
                                      for x in k))
    head = "".join(f"<th>{_esc(b)}</th>" for b in by) + "".join(
        f"<th>{_esc(lbl)}</th>" for lbl in values.values())
    body = []
    for k in keys:
        cells = "".join(_cell(x) for x in k)
        for c in values:
            r = per[c].get(k)
            if r is None or r["n"] == 0:
                cells += '<td class="num">–</td>'
            else:
                sd = "" if math.isnan(r["sd"]) else f" ± {r['sd']:.3g}"
                cells += f'<td class="num">{r["mean"]:.3g}{sd} ({r["n"]})</td>'
        body.append(f"<tr>{cells}</tr>")
    if not body:
        return "<p><em>no data</em></p>"
    return (f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"
            "<p>Cells: mean ± sd (n games with a value).</p>")


def _usable_trajectories(segments, *, max_segments: int, seed: int) -> tuple[list, str]:
    """Resampled trajectories of the segments that can be used, and a note on the others."""
    segs = list(segments or [])
    notes = []
    if len(segs) > max_segments:
        keep = np.sort(np.random.default_rng(seed).choice(len(segs), max_segments, replace=False))
        notes.append(f"{len(segs)} segments subsampled to {max_segments} (seed {seed})")
        segs = [segs[i] for i in keep]
    trajs, dropped = [], []
    for i, seg in enumerate(segs):
        try:
            t = resample_segments([seg])[0]
            if t.shape[1] != 3:
                raise ValueError(f"positions have {t.shape[1]} columns, expected 3")
            trajs.append(t)
        except ValueError as exc:
            eid = seg[0] if isinstance(seg, tuple | list) and seg else i
            dropped.append(f"{eid}: {exc}")
    if dropped:
        log.warning("dropped %d unusable segments: %s", len(dropped), "; ".join(dropped[:5]))
        notes.append(f"{len(dropped)} unusable segments left out (" + "; ".join(dropped[:3])
                     + (" …" if len(dropped) > 3 else "") + ")")
    return trajs, ". ".join(notes)


def _cluster_section(result: ClusterResult | None, n_seg: int, note: str = "") -> str:
    note = f"<p>{_esc(note)}.</p>" if note else ""
    if result is None:
        return f"<p>{n_seg} usable segments; too few to cluster.</p>{note}"
    sil = ", ".join(f"k={k}: {s:.2f}" for k, s in sorted(result.silhouettes.items())) or "–"
    sizes = ", ".join(f"{int(np.count_nonzero(result.labels == c))}" for c in range(result.k))
    return (f"<p>{n_seg} segments, {result.method} clustering on the DTW distance matrix. "
            f"Chosen: {_esc(result.criterion)}. Silhouettes: {_esc(sil)}. "
            f"Cluster sizes: {_esc(sizes)}. Segments resampled at 20 Hz (sample-and-hold, at "
            f"most 200 points) before DTW.</p>{note}")


def write_report(
    stats_table,
    segments: Sequence[tuple],
    out_path,
    *,
    queries: Mapping[str, str],
    provenance: str,
    extra_sections: Sequence[tuple[str, str]] = (),
    players: Mapping[str, str] | None = None,
    title: str = "Games with a purpose: pouring experiments reproduced",
    seed: int = 0,
    alpha: float = 0.05,
    max_segments: int = 200,
    segments_are: str = "while in contact with the hand",
) -> Path:
    """Write the report to `out_path` and return its path.

    Parameters
    ----------
    stats_table : pyarrow.Table or mapping
        One row per episode with `taskgames.analysis.table.COLUMNS` (optional ``player``).
    segments : sequence of (episode_id, times (n,), positions (n, 3))
        Query-selected trajectory segments for Fig. 5 (e.g. the mug while touching the hand).
    queries : dict
        Name -> the exact query text used; printed verbatim.
    provenance : str
        Plain text: how the data was made (command, seeds, versions).
    extra_sections : sequence of (title, html)
        Appended as their own sections; the html is inserted as is (trusted).
    players : dict or None
        episode_id -> meta.json ``player``, when the table has no ``player`` column.
    max_segments : int
        More segments than this are subsampled (seeded) before DTW, whose cost is quadratic in
        their number; the report says so.
    segments_are : str
        How the segments were selected, in words, for Fig. 5's title and caption.
    """
    cols = as_columns(stats_table)
    out_path = Path(out_path)
    for i, sec in enumerate(extra_sections):
        if not (isinstance(sec, tuple | list) and len(sec) == 2):
            raise ValueError(f"extra_sections[{i}] must be a (title, html) pair, got {sec!r}")

    trajs, seg_note = _usable_trajectories(segments, max_segments=max_segments, seed=seed)
    result = None
    if len(trajs) >= 2:
        log.info("clustering %d trajectories", len(trajs))
        result = cluster_trajectories(trajs, seed=seed)

    findings = evaluate_findings(cols, alpha=alpha)
    origin_rows, origin_text = data_origin(cols, players)
    ns = select(cols, cols["game"] == NO_SPILL)
    am = select(cols, cols["game"] == AMOUNT)

    figs = [
        ("fig5", fig5_trajectories(trajs, result, what=segments_are),
         f"Fig. 5 — trajectories of the mug {segments_are}: raw (left) and "
         "clustered after aligning them with dynamic time warping (right, thick = cluster mean)."),
        ("fig6", fig6_spills(cols),
         "Fig. 6 — number of games with spilled particles for each damping level."),
        ("fig7", fig7_height_angle_by_viscosity(cols),
         "Fig. 7 — height (left) and angle (right) of the container while tilted more than 30° "
         "above the maker, per damping level (box over games, triangle = mean)."),
        ("fig9", fig9_amount_and_duration(cols),
         "Fig. 9 — particles on the pancake maker (left; dashed = target 20) and duration of "
         "tilting (right) per container and fill level (mean ± sd)."),
        ("fig10", fig10_height_angle_by_fill(cols),
         "Fig. 10 — height (left) and angle (right) of the container per container and fill "
         "level (mean ± sd)."),
    ]
    fig_html = "".join(_figure(figure_to_base64(f), cap, fid) for fid, f, cap in figs)

    trends = []
    amount_cells = np.array([f"{c}/{f}" for c, f in zip(am["container"], am["fill_level"],
                                                       strict=True)], dtype=object)
    for game, sub, grp, grp_name in ((NO_SPILL, ns, ns["viscosity"], "damping level"),
                                     (AMOUNT, am, amount_cells, "container × fill level")):
        for col in ("pour_height_mean", "pour_angle_mean", "tilt_duration"):
            r = learning_trend(sub["trial"], sub[col], groups=grp)
            trends.append({"game": game, "value": col, "within": grp_name,
                           "slope per trial": r.statistic, "p": fmt_p(r.p), "n": r.n,
                           "note": r.reason})

    per_visc = _summary_table(ns, ("viscosity",), _NO_SPILL_VALUES)
    per_cell = _summary_table(am, ("container", "fill_level"), _AMOUNT_VALUES)
    query_html = "".join(
        f"<h3>{_esc(name)}</h3><pre>{_esc(q)}</pre>" for name, q in queries.items()
    ) or "<p><em>no queries recorded</em></p>"
    extra_html = "".join(
        f"<h2>{_esc(t)}</h2>\n<section>{h}</section>" for t, h in extra_sections
    )
    n_hold = sum(f.verdict == "holds" for f in findings)
    now = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")

    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{_esc(title)}</title>
<style>{_CSS}</style></head><body>
<h1>{_esc(title)}</h1>
<p>Generated {now}. {len(cols['episode_id'])} episodes ({ns['game'].size} pour-no-spill,
{am['game'].size} pour-amount), {len(trajs)} trajectory segments.
{n_hold} of {len(findings)} of the paper's findings hold on this data (α = {alpha}).</p>
<h2>Where the data came from</h2>
<div class="origin"><p>{origin_text}</p></div>
{_table(origin_rows)}
<h3>Provenance</h3><pre>{_esc(provenance)}</pre>
<h2>The paper's findings beside ours</h2>
{_findings_table(findings)}
<p>Verdicts: <b>holds</b> = the paper's direction and p &lt; α; <b>not significant</b> =
p ≥ α, in either direction (an opposite sign that is not significant refutes nothing);
<b>does not hold</b> = the opposite direction with p &lt; α (Fig. 9 left: a cell off target by
more than 25 %); <b>cannot test</b> = too little or constant data.</p>
<h2>Figures</h2>
{fig_html}
<h2>Trajectory clustering (Fig. 5)</h2>
{_cluster_section(result, len(trajs), seg_note)}
<h2>Pouring without spilling: per damping level</h2>
<h3>Spills (Fig. 6)</h3>
{_table(_round(spill_table(ns)))}
<h3>Per damping level</h3>
{per_visc}
<h2>Pouring the right amount: per container and fill level</h2>
{per_cell}
<h2>Learning over the trials</h2>
<p>Least-squares slope over the trial index within each condition (trial index and value
centred per condition, so the order in which conditions were played does not count; two-sided
t-test of slope = 0 with n − conditions − 1 degrees of freedom).</p>
{_table(_round(trends))}
<h2>Methods</h2>
<p>Fig. 5: segments resampled onto a 20 Hz clock (sample-and-hold, at most 200 points);
multivariate dynamic time warping (dtaidistance, C; square root of the summed squared Euclidean
distances of matched points, metres, no normalisation, no window); average-linkage hierarchical
clustering of the DTW distance matrix, the number of clusters chosen by the largest mean
silhouette over k = 2..6 (one cluster if it stays below 0.25); each trajectory warped onto its
cluster's medoid, the thick line is their point-wise mean. Correlations: Pearson (and Spearman
for the spill indicator), two-sided p, scipy.stats. Learning: within-condition least-squares
slope. Bottle vs mug: one-sided Mann-Whitney U. Rows with a missing value are left out of each
test; a test with fewer than 3 values or a constant column is reported as "cannot test".</p>
<h2>Queries used</h2>
{query_html}
{extra_html}
</body></html>
"""
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(page, encoding="utf-8")
    log.info("wrote report %s (%d bytes)", out_path, len(page))
    return out_path
