"""Dynamic time warping of 3-D trajectories (dtaidistance's C library) and resampling helpers.

The paper aligns the mug's trajectories "of different length in time" with DTW before
clustering them (Sec. III-D, Fig. 5). Distances here are dtaidistance's multivariate DTW:
the square root of the summed squared Euclidean distances between matched points along the
optimal warping path, in the trajectories' own units (metres); no z-normalisation, because the
height at which people pour is exactly what the clusters should separate.

Trajectories logged *on change* are first resampled onto a uniform clock (`resample`), so that a
long pause is not a single point and DTW's cost is bounded (`max_points`).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
from dtaidistance import dtw, dtw_ndim

# dtaidistance logs two INFO lines per distance matrix; keep them out of our progress output.
logging.getLogger("be.kuleuven.dtai.distance").setLevel(logging.WARNING)

__all__ = [
    "resample",
    "resample_segments",
    "as_trajectory",
    "dtw_distance",
    "dtw_distance_matrix",
    "warping_path",
    "align_to",
    "medoid_index",
]


def as_trajectory(x, *, name: str = "trajectory") -> np.ndarray:
    """Return `x` as a C-contiguous float64 array of shape (n_points, n_dims).

    A 1-D array is taken as a single dimension. Raises ``ValueError`` for empty input,
    more than two dimensions, or non-finite values.
    """
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise ValueError(f"{name} must have shape (n_points, n_dims), got shape {a.shape}")
    if a.shape[0] == 0:
        raise ValueError(f"{name} is empty (0 points); drop empty segments before DTW")
    if not np.all(np.isfinite(a)):
        bad = int(np.count_nonzero(~np.isfinite(a)))
        raise ValueError(f"{name} contains {bad} non-finite values; drop or fill them first")
    return np.ascontiguousarray(a)


def resample(
    times,
    values,
    *,
    hz: float | None = 20.0,
    n: int | None = None,
    kind: str = "hold",
    max_points: int = 200,
) -> tuple[np.ndarray, np.ndarray]:
    """Resample a time series onto a uniform clock.

    Parameters
    ----------
    times : array_like, shape (n_samples,)
        Sample times in seconds, non-decreasing.
    values : array_like, shape (n_samples, n_dims) or (n_samples,)
        Values at those times.
    hz : float or None
        Output rate; the output keeps the segment's duration, so a slower pour stays longer
        (which is what DTW then warps away). Ignored if `n` is given.
    n : int or None
        Exact number of output points, evenly spaced over ``[times[0], times[-1]]``.
    kind : {"hold", "linear"}
        ``"hold"`` keeps each sample until the next (the store's on-change semantics);
        ``"linear"`` interpolates between samples.
    max_points : int
        Upper bound on the output length (bounds DTW's quadratic cost).

    Returns
    -------
    t : ndarray, shape (m,)
    v : ndarray, shape (m, n_dims)
    """
    t = np.asarray(times, dtype=np.float64).ravel()
    v = as_trajectory(values, name="values")
    if t.shape[0] != v.shape[0]:
        raise ValueError(f"times has {t.shape[0]} samples but values has {v.shape[0]}")
    if np.any(np.diff(t) < 0):
        raise ValueError("times must be non-decreasing; sort the segment by time first")
    if kind not in ("hold", "linear"):
        raise ValueError(f"kind must be 'hold' or 'linear', got {kind!r}")
    if max_points < 2:
        raise ValueError(f"max_points must be >= 2, got {max_points!r}")
    duration = t[-1] - t[0]
    if n is None:
        if hz is None or hz <= 0:
            raise ValueError(f"give n or a positive hz, got n=None, hz={hz!r}")
        n = int(np.floor(duration * hz)) + 1
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n!r}")
    n = max(1, min(int(n), max_points))
    if duration == 0 or n == 1:
        return t[:1].copy(), v[-1:].copy()
    tq = np.linspace(t[0], t[-1], n)
    if kind == "hold":
        idx = np.searchsorted(t, tq, side="right") - 1
        out = v[np.clip(idx, 0, len(t) - 1)]
    else:
        # Duplicate times would make interp ill-defined; keep the last value at each time.
        keep = np.append(np.diff(t) > 0, True)
        out = np.column_stack([np.interp(tq, t[keep], v[keep, d]) for d in range(v.shape[1])])
    return tq, np.ascontiguousarray(out)


def resample_segments(segments, **kwargs) -> list[np.ndarray]:
    """Resample every ``(episode_id, times, positions)`` segment; see `resample` for kwargs.

    Returns the resampled positions, one array of shape (m_i, n_dims) per segment.
    """
    out = []
    for i, seg in enumerate(segments):
        try:
            _eid, times, pos = seg
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"segment {i} must be (episode_id, times, positions), got {type(seg).__name__}"
            ) from exc
        out.append(resample(times, pos, **kwargs)[1])
    return out


def dtw_distance(a, b, *, window: int | None = None) -> float:
    """DTW distance between two trajectories (any lengths, same number of dimensions).

    Parameters
    ----------
    a : array_like, shape (n, d)
    b : array_like, shape (m, d)
    window : int or None
        Sakoe-Chiba band half-width in samples; None for no constraint.
    """
    a = as_trajectory(a, name="a")
    b = as_trajectory(b, name="b")
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"a has {a.shape[1]} dimensions but b has {b.shape[1]}")
    return float(dtw_ndim.distance_fast(a, b, window=window))


def dtw_distance_matrix(
    series: Sequence, *, window: int | None = None, parallel: bool = False
) -> np.ndarray:
    """Symmetric matrix of pairwise DTW distances.

    Parameters
    ----------
    series : sequence of array_like, each shape (n_i, d)
    window : int or None
        Sakoe-Chiba band half-width in samples.
    parallel : bool
        Use dtaidistance's OpenMP threads (off by default: the machine is shared).

    Returns
    -------
    D : ndarray, shape (n_series, n_series)
        Zero diagonal; ``scipy.spatial.distance.squareform(D)`` gives the condensed form.
    """
    arrs = [as_trajectory(s, name=f"series[{i}]") for i, s in enumerate(series)]
    if not arrs:
        raise ValueError("no series given; need at least one trajectory")
    dims = {a.shape[1] for a in arrs}
    if len(dims) != 1:
        raise ValueError(f"all series must have the same number of dimensions, got {sorted(dims)}")
    n = len(arrs)
    if n == 1:
        return np.zeros((1, 1))
    cond = np.asarray(
        dtw_ndim.distance_matrix_fast(arrs, window=window, compact=True, parallel=parallel),
        dtype=np.float64,
    )
    D = np.zeros((n, n))
    iu = np.triu_indices(n, k=1)
    D[iu] = cond
    D[(iu[1], iu[0])] = cond
    return D


def warping_path(a, b, *, window: int | None = None) -> list[tuple[int, int]]:
    """Optimal warping path between `a` (n, d) and `b` (m, d) as ``[(i, j), ...]``.

    Starts at (0, 0), ends at (n-1, m-1), both indices non-decreasing.
    """
    a = as_trajectory(a, name="a")
    b = as_trajectory(b, name="b")
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"a has {a.shape[1]} dimensions but b has {b.shape[1]}")
    if len(a) == 1 or len(b) == 1:
        return [(i, j) for i in range(len(a)) for j in range(len(b))]
    path = dtw.warping_path(a, b, use_ndim=True, use_c=True, window=window)
    return [(int(i), int(j)) for i, j in path]


def align_to(reference, series, *, window: int | None = None) -> np.ndarray:
    """Warp `series` onto the time axis of `reference`.

    Every reference sample gets the mean of the `series` samples the warping path matches to it,
    so the result has the reference's length and the aligned trajectories of a cluster can be
    averaged point by point.

    Parameters
    ----------
    reference : array_like, shape (n, d)
    series : array_like, shape (m, d)

    Returns
    -------
    aligned : ndarray, shape (n, d)
    """
    ref = as_trajectory(reference, name="reference")
    s = as_trajectory(series, name="series")
    path = np.asarray(warping_path(ref, s, window=window))
    sums = np.zeros_like(ref)
    counts = np.zeros(len(ref))
    np.add.at(sums, path[:, 0], s[path[:, 1]])
    np.add.at(counts, path[:, 0], 1.0)
    return sums / counts[:, None]


def medoid_index(D) -> int:
    """Index of the medoid of a square distance matrix (smallest summed distance; first on ties)."""
    D = np.asarray(D, dtype=np.float64)
    if D.ndim != 2 or D.shape[0] != D.shape[1] or D.shape[0] == 0:
        raise ValueError(f"D must be a non-empty square matrix, got shape {D.shape}")
    return int(np.argmin(D.sum(axis=1)))
