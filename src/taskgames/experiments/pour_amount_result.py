"""What the pour-amount robot experiment measured: one outcome per pour, the table, the plot and
the report's section (:class:`PourAmountResult`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from taskgames.experiments.game_demos import LearnedModels
from taskgames.games.pour_amount import FILL_LEVELS


@dataclass(frozen=True)
class PourOutcome:
    """One robot pour."""

    model: str
    container: str
    fill_level: int
    target: int
    poured: int
    """Particles on the maker at the end."""
    spilled: int
    left: int
    duration: float
    max_tilt_deg: float
    ended: str
    """'tilted back', 'came to rest' or 'time limit'."""
    t: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    theta: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    rho: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    theta_dot: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    """Commanded θ̇ (rad/s) at every control step."""


def reachable(o: PourOutcome) -> bool:
    """Whether the container held at least the target."""
    return FILL_LEVELS[o.fill_level] >= o.target


@dataclass
class PourAmountResult:
    """What the experiment measured; ``report_section()`` gives the report's section."""

    outcomes: list[PourOutcome]
    models: LearnedModels
    targets: tuple[int, ...]
    sensor: str
    out: Path | None = None
    plot: Path | None = None

    def rows(self) -> list[dict]:
        """One row per situation (target, container, fill level).

        Both models' poured, spilled, error and end reason.
        """
        by = {(o.model, o.container, o.fill_level, o.target): o for o in self.outcomes}
        rows = []
        for (m, c, lv, tg), o in sorted(by.items(), key=lambda kv: (kv[0][3], kv[0][1],
                                                                   kv[0][2])):
            if m != "ExtGMM":
                continue
            g = by.get(("GeoGMM", c, lv, tg))
            rows.append({
                "target": tg, "container": c,
                "fill level": f"{lv} ({FILL_LEVELS[lv]})" + ("" if reachable(o) else
                                                              " < target"),
                "ExtGMM poured": o.poured, "ExtGMM spilled": o.spilled,
                "ExtGMM error": o.poured - tg,
                "GeoGMM poured": g.poured if g else None,
                "GeoGMM spilled": g.spilled if g else None,
                "GeoGMM error": (g.poured - tg) if g else None,
                "ExtGMM ended": o.ended, "GeoGMM ended": g.ended if g else None,
            })
        return rows

    def within(self, tol: int = 3) -> dict[str, str]:
        """Per model: pours within ``tol`` of the target, over the pours that can reach it (a
        container holding fewer particles than the target cannot).
        """
        out = {}
        for m in ("ExtGMM", "GeoGMM"):
            os_ = [o for o in self.outcomes if o.model == m and reachable(o)]
            ok = sum(abs(o.poured - o.target) <= tol for o in os_)
            mae = np.mean([abs(o.poured - o.target) for o in os_]) if os_ else float("nan")
            skipped = sum(1 for o in self.outcomes if o.model == m and not reachable(o))
            extra = f" ({skipped} with fewer particles than the target left out)" if skipped else ""
            out[m] = (f"{ok}/{len(os_)} pours within ±{tol}, mean |error| {mae:.1f} "
                      f"particles{extra}")
        return out

    def print_table(self, console=None) -> None:
        """Print :meth:`rows` as a rich table on ``console`` (a new one by default)."""
        from rich.console import Console
        from rich.table import Table

        console = console or Console()
        rows = self.rows()
        cols = ["target", "container", "fill level", "ExtGMM poured", "ExtGMM spilled",
                "GeoGMM poured", "GeoGMM spilled", "ExtGMM ended", "GeoGMM ended"]
        t = Table(title="Robot pours the right amount (particles on the maker)")
        for c in cols:
            t.add_column(c)
        for r in rows:
            t.add_row(*[str(r[c]) for c in cols])
        console.print(t)
        for m, s in self.within().items():
            console.print(f"{m}: {s}")
        console.print(f"demonstrations: {self.models.players()}; sensor: {self.sensor}")

    def report_section(self) -> tuple[str, str]:
        """The report's section: ``(title, HTML)`` with the setup, the table and the figure."""
        from taskgames.analysis.report import figure_html, table_html

        summ = self.within()
        players = ", ".join(f"{n} {k}" for k, n in self.models.players().items())
        parts = [
            "<p>The simulated iiwa, the container already in its gripper above the maker, pours "
            "with action models learned from the pour-amount game's demonstrations "
            f"({players}). ξ = container origin (y, z) relative to the maker and tilt θ; "
            f"ρ = ({', '.join(_FEATURE_TEXT[f] for f in self.models.features)}), read every "
            "10 ms from the simulated sensor. The pouring segments were selected with the "
            "Prolog query</p>",
            f"<pre>{_esc(self.models.query)}</pre>",
            f"<p>ExtGMM: {_esc(summ['ExtGMM'])}. GeoGMM: {_esc(summ['GeoGMM'])}. "
            f"Targets {', '.join(map(str, self.targets))} (the games used 20).</p>",
            self._geo_note(),
            table_html(self.rows(), ["target", "container", "fill level", "ExtGMM poured",
                                     "ExtGMM spilled", "GeoGMM poured", "GeoGMM spilled",
                                     "ExtGMM ended", "GeoGMM ended"]),
        ]
        fig = self.figure()
        parts.append(figure_html(fig, "Particles on the maker against the target, per "
                                      "container; the points of one target are the fill levels "
                                      "1..4 from left to right; dashed: poured = target, grey: "
                                      "±3 particles. A fill level below the target cannot "
                                      "reach it (fill level 1 holds 20)."))
        import matplotlib.pyplot as plt

        plt.close(fig)
        return "Robot pours the right amount (learned from the games)", "\n".join(parts)

    def _geo_note(self) -> str:
        """Why GeoGMM pours (almost) nothing, when it does: not a bug (issue 16)."""
        geo = [o.poured for o in self.outcomes if o.model == "GeoGMM"]
        if not geo or np.median(geo) >= 3:
            return ""
        dry = sum(p == 0 for p in geo)
        return ("<p>Why GeoGMM pours nothing "
                f"({dry} of {len(geo)} pours put no particle on the maker): it is not a bug. "
                "On ξ = (y, z, θ) alone the demonstrations contradict each other: every tilt "
                "below the pouring angle was passed while tilting up, while creeping on and "
                "while tilting back, so the regression E[ξ̇ | ξ] averages these and comes to "
                "rest far below the angle at which the mix runs (about 100° for the mug, 125° "
                "for the bottle). A geometric model cannot know when to stop (the paper's "
                "point); here it cannot even know when to go on. ExtGMM tells the phases apart "
                "by ρ (how much has left, how fast, what is left).</p>")

    def figure(self):
        """Figure: poured against target per container for both models, the ±3 band shaded."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(9, 3.8), sharey=True)
        lo, hi = min(self.targets) - 5, max(self.targets) + 5
        for ax, c in zip(axes, ("mug", "bottle"), strict=True):
            for m, mk, col in (("ExtGMM", "o", "tab:blue"), ("GeoGMM", "x", "tab:red")):
                os_ = [o for o in self.outcomes if o.model == m and o.container == c]
                if not os_:
                    continue
                jitter = np.array([(o.fill_level - 2.5) * 0.4 for o in os_])
                ax.scatter([o.target for o in os_] + jitter, [o.poured for o in os_],
                           marker=mk, color=col, label=m)
                hi = max(hi, max(o.poured for o in os_) + 3)
            ax.plot([lo, max(self.targets) + 5], [lo, max(self.targets) + 5], "k--", lw=0.8)
            ax.fill_between([lo, max(self.targets) + 5], [lo - 3, max(self.targets) + 2],
                            [lo + 3, max(self.targets) + 8], color="0.85", zorder=0)
            ax.set_title(c)
            ax.set_xlabel("target (particles)")
            if ax.get_legend_handles_labels()[0]:  # a container without pours has none
                ax.legend(fontsize=8)
        axes[0].set_ylabel("poured onto the maker (particles)")
        axes[0].set_ylim(0, hi)
        fig.tight_layout()
        return fig


_FEATURE_TEXT = {"poured": "particles that left the container / target",
                 "rate": "particles per second that left in the last 0.2 s / target",
                 "fill": "initial particles / 80",
                 "remaining": "particles still in the container / target",
                 "reserve": "particles still in the container / target, at most 1",
                 "togo": "particles still to pour, at most 10, / 10",
                 "flow": "particles per second that left in the last 0.2 s / 20",
                 "empty": "1 when the target is all the container holds (empty it), else 0"}


def _esc(s: str) -> str:
    import html

    return html.escape(s, quote=True)
