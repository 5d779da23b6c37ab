"""The paper's reported findings (Sec. IV) and a verdict on each from our per-episode table.

Each finding names the test that decides it and the direction the paper reports; the verdict is

* ``holds`` - the effect has the paper's direction and p < alpha,
* ``not significant`` - p >= alpha, whichever the sign of the effect (an opposite sign that is
  not significant refutes nothing),
* ``does not hold`` - the opposite direction with p < alpha (or, for Fig. 9 left, a cell off
  target),
* ``cannot test`` - too little or degenerate data (the reason is given).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from taskgames.analysis.stats import (
    TestResult,
    compare_groups,
    condition_summary,
    learning_trend,
    pearson,
    spearman,
)
from taskgames.analysis.table import Columns, select

__all__ = ["Finding", "evaluate_findings", "NO_SPILL", "AMOUNT", "TARGET_PARTICLES"]

NO_SPILL = "pour-no-spill"
AMOUNT = "pour-amount"
TARGET_PARTICLES = 20
TARGET_TOLERANCE = 0.25  # a cell "reasonably close" to the target: mean within 25 % of it

HOLDS, NOT_SIG, FAILS, UNTESTABLE = "holds", "not significant", "does not hold", "cannot test"


@dataclass(frozen=True)
class Finding:
    """One of the paper's findings beside ours.

    Attributes
    ----------
    key : str
        Short identifier, e.g. ``"spill_vs_viscosity"``.
    figure : str
        Where the paper shows it, e.g. ``"Fig. 6"``.
    claim : str
        The finding in words.
    paper : str
        What the paper reports as evidence.
    ours : str
        Our numbers and the test used.
    verdict : str
        One of ``holds``, ``not significant``, ``does not hold``, ``cannot test``.
    tests : tuple of TestResult
    """

    key: str
    figure: str
    claim: str
    paper: str
    ours: str
    verdict: str
    tests: tuple = field(default_factory=tuple)


def _directional(res: TestResult, sign: int, alpha: float) -> str:
    if not res.ok:
        return UNTESTABLE
    if not res.p < alpha:
        return NOT_SIG
    return HOLDS if np.sign(res.statistic) == sign else FAILS


def _game(cols: Columns, game: str) -> Columns:
    return select(cols, cols["game"] == game)


def _combine(verdicts: list[str]) -> str:
    """All parts must hold; the weakest part decides otherwise."""
    for v in (UNTESTABLE, FAILS, NOT_SIG):
        if v in verdicts:
            return v
    return HOLDS


def evaluate_findings(cols: Columns, *, alpha: float = 0.05) -> list[Finding]:
    """Test each of the paper's Sec. IV findings on `cols` (see `as_columns`)."""
    out: list[Finding] = []
    ns = _game(cols, NO_SPILL)
    am = _game(cols, AMOUNT)

    spilled_any = np.where(np.isfinite(ns["spilled"]), (ns["spilled"] > 0).astype(float), np.nan)
    r = spearman(ns["viscosity"], spilled_any)
    out.append(Finding(
        "spill_vs_viscosity", "Fig. 6", "Fewer games with spilled particles at higher viscosity",
        "yes: spills in almost all trials at high fluidity, fewer as viscosity increases "
        "(counts per level, no test reported)",
        f"Spearman between damping level and 'spilled > 0' per game: {r.describe('ρ')}",
        _directional(r, -1, alpha), (r,),
    ))

    r = pearson(ns["viscosity"], ns["pour_height_mean"])
    out.append(Finding(
        "height_vs_viscosity", "Fig. 7 left", "Pouring height increases with viscosity",
        "yes: Pearson correlation of height and viscosity level significant, p = 0.0001",
        f"Pearson of damping level and mean height while tilted above the maker: "
        f"{r.describe('r')}",
        _directional(r, +1, alpha), (r,),
    ))

    r = pearson(ns["viscosity"], ns["pour_angle_mean"])
    out.append(Finding(
        "angle_vs_viscosity", "Fig. 7 right", "Tilt angle increases with viscosity",
        "yes, generally (except at the lowest damping, the first game played); no test reported",
        f"Pearson of damping level and mean tilt angle: {r.describe('r')}",
        _directional(r, +1, alpha), (r,),
    ))

    for col, what in (("pour_height_mean", "height"), ("tilt_duration", "tilt duration")):
        r = learning_trend(ns["trial"], ns[col], groups=ns["viscosity"])
        out.append(Finding(
            f"learning_{col}", "Sec. IV-A", f"The {what} decreases as the trials advance",
            "yes: 'both duration and height decreased when the game advances to the next round' "
            "(no test reported)",
            f"slope of {what} over the trial index within each damping level: "
            f"{r.describe('slope')}",
            _directional(r, -1, alpha), (r,),
        ))

    cells = condition_summary(am, "on_maker", ("container", "fill_level"))
    cells = [c for c in cells if c["container"] is not None and c["n"] > 0]
    if not cells:
        verdict, ours = UNTESTABLE, "no pour-amount games with a particle count"
    else:
        tol = TARGET_TOLERANCE * TARGET_PARTICLES
        off = [c for c in cells if abs(c["mean"] - TARGET_PARTICLES) > tol]
        worst = max(cells, key=lambda c: abs(c["mean"] - TARGET_PARTICLES))
        verdict = FAILS if off else HOLDS
        ours = (
            f"{len(cells) - len(off)} of {len(cells)} container × fill cells have a mean within "
            f"±{tol:g} of {TARGET_PARTICLES}; farthest: {worst['container']} fill "
            f"{worst['fill_level']} mean {worst['mean']:.1f}"
        )
    out.append(Finding(
        "amount_on_target", "Fig. 9 left",
        f"Particles on the maker close to the target of {TARGET_PARTICLES} for every container "
        "and fill level",
        "yes: 'reasonably close to the target amount of 20 particles' at all fill levels",
        ours, verdict,
    ))

    bottle = am["tilt_duration"][am["container"] == "bottle"]
    mug = am["tilt_duration"][am["container"] == "mug"]
    r = compare_groups(bottle, mug, alternative="greater")
    med = (
        f"median {np.nanmedian(bottle):.2f} s vs {np.nanmedian(mug):.2f} s; "
        if r.ok else ""
    )
    out.append(Finding(
        "bottle_longer", "Fig. 9 right", "The bottle is tilted longer than the mug",
        "yes: 'the user generally poured longer when the container was a bottle' (no test)",
        f"tilt duration bottle vs mug, {med}one-sided Mann-Whitney: {r.describe('U')}",
        UNTESTABLE if not r.ok else (HOLDS if r.p < alpha else NOT_SIG), (r,),
    ))

    parts, tests, verdicts = [], [], []
    for cont in ("mug", "bottle"):
        sub = select(am, am["container"] == cont)
        r = pearson(sub["fill_level"], sub["pour_height_mean"])
        tests.append(r)
        verdicts.append(_directional(r, -1, alpha))
        parts.append(f"{cont}: {r.describe('r')}")
    out.append(Finding(
        "height_vs_fill", "Fig. 10 left", "Height decreases as the fill level increases "
        "(both containers)",
        "yes, on average, for both containers (no test reported)",
        "Pearson of fill level and mean height — " + "; ".join(parts),
        _combine(verdicts), tuple(tests),
    ))

    parts, tests = [], []
    for cont in ("mug", "bottle"):
        sub = select(am, am["container"] == cont)
        r = pearson(sub["fill_level"], sub["pour_angle_mean"])
        tests.append(r)
        parts.append(f"{cont}: {r.describe('r')}")
    if not all(t.ok for t in tests):
        verdict = UNTESTABLE
    elif not all(t.p < alpha for t in tests):
        verdict = NOT_SIG
    else:
        verdict = FAILS if np.sign(tests[0].statistic) == np.sign(tests[1].statistic) else HOLDS
    out.append(Finding(
        "angle_vs_fill", "Fig. 10 right",
        "Tilt angle changes with fill level in opposite directions for mug and bottle",
        "yes: 'opposing results with respect to the tilting angle for the different container "
        "types' (no test; the authors call for more trials)",
        "Pearson of fill level and mean angle — " + "; ".join(parts),
        verdict, tuple(tests),
    ))
    return out
