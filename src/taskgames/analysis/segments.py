"""Cutting an object's logged trajectory into the segments a query selected.

A query such as ``holds_tt(contacts(mug, hand), I, TL)`` yields time intervals; Fig. 5 needs the
mug's positions inside each of them. States are logged on change and hold until the next row, so
a segment starts with the state that holds at the interval's begin (re-stamped to the begin) and
ends with the state that holds at its end.
"""

from __future__ import annotations

import numpy as np

__all__ = ["cut_segments"]


def cut_segments(
    episode_id: str,
    times,
    values,
    intervals,
    *,
    min_duration: float = 0.0,
) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Segments of a sample-and-hold series inside each interval.

    Parameters
    ----------
    episode_id : str
    times : array_like, shape (n,)
        Row times, non-decreasing.
    values : array_like, shape (n, d)
        Row values (e.g. positions).
    intervals : iterable of (begin, end)
        Closed time intervals, e.g. from a ``holds_tt`` query.
    min_duration : float
        Intervals shorter than this (s) are skipped (brief touches are not pours).

    Returns
    -------
    segments : list of (episode_id, times (m,), values (m, d))
        In interval order, clipped to ``[times[0], times[-1]]`` (where states are defined);
        intervals wholly outside are skipped.
    """
    t = np.asarray(times, dtype=np.float64).ravel()
    v = np.asarray(values, dtype=np.float64)
    if v.ndim == 1:
        v = v[:, None]
    if v.shape[0] != t.shape[0]:
        raise ValueError(f"times has {t.shape[0]} rows but values has {v.shape[0]}")
    if t.size == 0:
        return []
    if np.any(np.diff(t) < 0):
        raise ValueError("times must be non-decreasing; sort the rows by time first")
    out = []
    for k, iv in enumerate(intervals):
        try:
            b, e = (float(x) for x in iv)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"interval {k} must be (begin, end), got {iv!r}") from exc
        if e < b:
            raise ValueError(f"interval {k} ends before it begins: ({b}, {e})")
        if e - b < min_duration or e < t[0] or b > t[-1]:
            continue
        # states are defined from the first to the last row (schema.py); clip to that
        b, e = max(b, t[0]), min(e, t[-1])
        first = int(np.searchsorted(t, b, side="right") - 1)  # the row holding at b
        last = int(np.searchsorted(t, e, side="right") - 1)   # the row holding at e
        seg_t = t[first:last + 1].copy()
        seg_v = v[first:last + 1].copy()
        seg_t[0] = b
        if seg_t[-1] < e:  # the last state holds until the interval ends
            seg_t = np.append(seg_t, e)
            seg_v = np.vstack([seg_v, seg_v[-1:]])
        out.append((episode_id, seg_t, seg_v))
    return out
