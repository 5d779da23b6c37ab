"""Per-condition statistics, learning trends and correlations of the per-episode table.

Every test returns a `TestResult`; degenerate input (fewer than 3 finite pairs, a constant
column) gives ``ok=False`` with the reason instead of NaN or an exception, so a report over a
small or odd data set still renders.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats as sps

from taskgames.analysis.table import Columns

__all__ = [
    "TestResult",
    "pearson",
    "spearman",
    "learning_trend",
    "compare_groups",
    "condition_summary",
    "spill_table",
    "fmt_p",
]

MIN_N = 3


@dataclass(frozen=True)
class TestResult:
    """One statistical test.

    Attributes
    ----------
    test : str
        ``"pearson"``, ``"spearman"``, ``"linregress"`` or ``"mannwhitney"``.
    statistic : float
        r, rho, slope or U; NaN when not ok.
    p : float
        Two-sided p-value (one-sided for ``compare_groups`` with an alternative); NaN when not ok.
    n : int
        Finite observations used.
    ok : bool
        False when the test could not be run; `reason` says why.
    reason : str
    intercept : float
        linregress only, else NaN.
    """

    test: str
    statistic: float
    p: float
    n: int
    ok: bool = True
    reason: str = ""
    intercept: float = math.nan

    def describe(self, symbol: str | None = None) -> str:
        """Short human text, e.g. ``"r=0.62, p=0.0001, n=80"``."""
        sym = symbol or {"pearson": "r", "spearman": "ρ", "linregress": "slope",
                         "mannwhitney": "U"}.get(self.test, "stat")
        if not self.ok:
            return f"not computed ({self.reason})"
        return f"{sym}={_fmt(self.statistic)}, p={fmt_p(self.p)}, n={self.n}"


def _fmt(v: float) -> str:
    return "nan" if not np.isfinite(v) else f"{v:.3g}"


def fmt_p(p: float) -> str:
    """A p-value for people: two significant digits, scientific below 1e-4, "–" for NaN."""
    if not np.isfinite(p):
        return "–"
    return f"{p:.2g}" if p >= 1e-4 else f"{p:.1e}"


def _fail(test: str, n: int, reason: str) -> TestResult:
    return TestResult(test, math.nan, math.nan, n, ok=False, reason=reason)


def _pairs(x, y, test: str) -> tuple[np.ndarray, np.ndarray] | TestResult:
    x = np.asarray(x, dtype=np.float64).ravel()
    y = np.asarray(y, dtype=np.float64).ravel()
    if x.shape != y.shape:
        raise ValueError(f"x has {x.size} values but y has {y.size}; pass paired values")
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if x.size < MIN_N:
        return _fail(test, int(x.size), f"needs at least {MIN_N} finite pairs, got {x.size}")
    for name, v in (("x", x), ("y", y)):
        # relative test: float noise on a constant (e.g. 0.15000000001) is still constant
        if np.ptp(v) <= 1e-9 * max(1.0, float(np.abs(v).max())):
            return _fail(test, int(x.size), f"{name} is constant (all {v[0]:.4g})")
    return x, y


def pearson(x, y) -> TestResult:
    """Pearson product-moment correlation with its two-sided p-value (NaN pairs dropped)."""
    pr = _pairs(x, y, "pearson")
    if isinstance(pr, TestResult):
        return pr
    r, p = sps.pearsonr(*pr)
    return TestResult("pearson", float(r), float(p), int(pr[0].size))


def spearman(x, y) -> TestResult:
    """Spearman rank correlation with its two-sided p-value (NaN pairs dropped)."""
    pr = _pairs(x, y, "spearman")
    if isinstance(pr, TestResult):
        return pr
    rho, p = sps.spearmanr(*pr)
    return TestResult("spearman", float(rho), float(p), int(pr[0].size))


def learning_trend(trial, y, *, groups=None) -> TestResult:
    """Least-squares slope of `y` over the trial index, with the two-sided p-value of slope = 0.

    With `groups` (e.g. the viscosity level of each row) the slope is the *within-condition* one
    (fixed effects): trial and `y` are centred per group before the fit and the t-test has
    n - n_groups - 1 degrees of freedom. So the trend is the improvement from one trial to the
    next under the same condition, not the order in which the conditions were played.
    """
    t = np.asarray(trial, dtype=np.float64).ravel()
    v = np.asarray(y, dtype=np.float64).ravel()
    if t.shape != v.shape:
        raise ValueError(f"trial has {t.size} values but y has {v.size}")
    if groups is None:
        pr = _pairs(t, v, "linregress")
        if isinstance(pr, TestResult):
            return pr
        res = sps.linregress(*pr)
        return TestResult("linregress", float(res.slope), float(res.pvalue), int(pr[0].size),
                          intercept=float(res.intercept))
    g = np.asarray(groups, dtype=object).ravel()
    if g.shape != v.shape:
        raise ValueError(f"groups has {g.size} values but y has {v.size}")
    keep = np.isfinite(t) & np.isfinite(v)
    t, v, g = t[keep], v[keep], g[keep]
    tc, vc = t.copy(), v.copy()
    labels = list(dict.fromkeys(g.tolist()))
    for key in labels:
        m = g == key
        tc[m] -= t[m].mean()
        vc[m] -= v[m].mean()
    n, df = int(t.size), int(t.size) - len(labels) - 1
    if df < 1:
        return _fail("linregress", n,
                     f"needs more rows than groups + 1, got {n} rows in {len(labels)} groups")
    sxx = float(tc @ tc)
    if sxx == 0:
        return _fail("linregress", n, "trial index does not vary within any condition")
    if np.ptp(vc) == 0:
        return _fail("linregress", n, "y is constant within every condition")
    slope = float(tc @ vc) / sxx
    sse = float(((vc - slope * tc) ** 2).sum())
    se = math.sqrt(sse / df / sxx)
    p = 0.0 if se == 0 else float(2 * sps.t.sf(abs(slope / se), df))
    return TestResult("linregress", slope, p, n, intercept=float(v.mean() - slope * t.mean()))


def compare_groups(a, b, *, alternative: str = "two-sided") -> TestResult:
    """Mann-Whitney U test of sample `a` against `b` (``alternative="greater"``: a tends larger).

    Rank-based, so it needs no normality of pour durations.
    """
    a = np.asarray(a, dtype=np.float64).ravel()
    b = np.asarray(b, dtype=np.float64).ravel()
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    n = int(a.size + b.size)
    if a.size < 2 or b.size < 2:
        return _fail("mannwhitney", n,
                     f"needs at least 2 values per group, got {a.size} and {b.size}")
    if np.ptp(np.concatenate([a, b])) == 0:
        return _fail("mannwhitney", n, "all values are equal")
    u, p = sps.mannwhitneyu(a, b, alternative=alternative)
    return TestResult("mannwhitney", float(u), float(p), n)


def _sort_key(v):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return (1, "")
    return (0, v) if isinstance(v, int | float) else (0, str(v))


def _key(v):
    """Group key: NaN -> None (NaN != NaN would split a group), integral floats -> int."""
    if isinstance(v, float) and math.isnan(v):
        return None
    if isinstance(v, float) and v.is_integer():
        return int(v)
    return v


def condition_summary(cols: Columns, value: str, by: tuple[str, ...] | str) -> list[dict]:
    """Mean, standard deviation (ddof=1) and more of column `value` per condition.

    Parameters
    ----------
    cols : dict of ndarray
        From `taskgames.analysis.table.as_columns`.
    value : str
        A numeric column, e.g. ``"pour_height_mean"``.
    by : str or tuple of str
        Condition columns, e.g. ``"viscosity"`` or ``("container", "fill_level")``.

    Returns
    -------
    rows : list of dict
        One per condition present (sorted), keys: the `by` columns, ``n`` (finite values),
        ``n_missing``, ``mean``, ``sd``, ``median``, ``min``, ``max``; NaN where undefined
        (``sd`` needs n >= 2).
    """
    by = (by,) if isinstance(by, str) else tuple(by)
    for c in (value, *by):
        if c not in cols:
            raise ValueError(f"no column {c!r} in the table; columns are {sorted(cols)}")
    v = np.asarray(cols[value], dtype=np.float64)
    keys = list(zip(*[[_key(x) for x in cols[c].tolist()] for c in by], strict=True))
    rows = []
    for key in sorted(set(keys), key=lambda k: tuple(_sort_key(x) for x in k)):
        m = np.array([k == key for k in keys], dtype=bool)
        vals = v[m]
        fin = vals[np.isfinite(vals)]
        row = dict(zip(by, key, strict=True))
        row.update(
            n=int(fin.size),
            n_missing=int(vals.size - fin.size),
            mean=float(fin.mean()) if fin.size else math.nan,
            sd=float(fin.std(ddof=1)) if fin.size >= 2 else math.nan,
            median=float(np.median(fin)) if fin.size else math.nan,
            min=float(fin.min()) if fin.size else math.nan,
            max=float(fin.max()) if fin.size else math.nan,
        )
        rows.append(row)
    return rows


def spill_table(cols: Columns, *, level: str = "viscosity") -> list[dict]:
    """Per damping level: games, games with spilled particles (> 0), their share, mean spilled.

    Rows with a null level (other games) are left out.
    """
    for c in (level, "spilled"):
        if c not in cols:
            raise ValueError(f"no column {c!r} in the table; columns are {sorted(cols)}")
    lv = np.asarray(cols[level], dtype=np.float64)
    sp = np.asarray(cols["spilled"], dtype=np.float64)
    rows = []
    for lev in np.unique(lv[np.isfinite(lv)]):
        m = lv == lev
        s = sp[m]
        fin = s[np.isfinite(s)]
        with_spill = int(np.count_nonzero(fin > 0))
        rows.append({
            level: _key(float(lev)),
            "games": int(m.sum()),
            "games_with_spill": with_spill,
            "share": with_spill / fin.size if fin.size else math.nan,
            "mean_spilled": float(fin.mean()) if fin.size else math.nan,
        })
    return rows
