"""Answers as the worker sends them, made whole: a run of ``n`` answers equal to the one
before comes as the number ``n`` (runner.pl ``emit_answer/4``) and is copied here. Value
rows: the worker sends ``{"$tg_rows": [function, timeline, object, k0, k1]}`` for a binding
that is a body's rows from ``simulator_value_tt`` (runner.pl), and they are filled in here
from the index the facts were written from: the same float64 values, copied by numpy
instead of printed and parsed as text.
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Callable, Iterator
from itertools import repeat
from typing import Any

import numpy as np

from taskgames.timeline.index import TimelineIndex

KEY = "$tg_rows"
_SLICES = {"position": (0, 3), "orientation": (3, 7), "lin_vel": (7, 10),
           "ang_vel": (10, 13)}


def rows_of(index: TimelineIndex, function: str, obj: str, k0: int, k1: int) -> list:
    """Rows ``k0..k1`` (1-based, inclusive) of ``obj``'s series as ``simulator_value_tt``
    binds them (see ``row_value_/8`` in taskgames.pl).
    """
    times, vals = index.series[obj]
    if not (isinstance(k0, int) and isinstance(k1, int) and 1 <= k0 <= k1 <= len(times)):
        raise ValueError(f"rows {k0!r}..{k1!r} outside the {len(times)} rows of {obj!r}")
    v = vals[k0 - 1:k1]
    if function in _SLICES:
        a, b = _SLICES[function]
        return v[:, a:b].tolist()
    lo, hi = v[:, 13:16].tolist(), v[:, 16:19].tolist()
    if function == "bbox":
        return [[x, y] for x, y in zip(lo, hi, strict=True)]
    if function != "data":
        raise ValueError(f"unknown function {function!r}")
    t = times[k0 - 1:k1]
    eps = index.config.eps
    bodies = set(index.bodies)
    # In the order of the bcontact/5 facts: each contacts fluent between two bodies, once
    # per interval, and the same float comparisons (T >= B - Eps, T < E - Eps).
    others, masks = [], []
    for key, iv in index.fluents.items():
        if key[0] != "contacts" or key[1] not in bodies or key[2] not in bodies:
            continue
        for me, other in ((key[1], key[2]), (key[2], key[1])):
            if me != obj:
                continue
            for b, e in zip(iv.begins.tolist(), iv.ends.tolist(), strict=True):
                others.append(other)
                masks.append((t >= b - eps) & (t < e - eps))
    pos, quat = v[:, 0:3].tolist(), v[:, 3:7].tolist()
    lv, av = v[:, 7:10].tolist(), v[:, 10:13].tolist()
    contacts = _contacts_per_row(others, masks, len(t))
    return [[ti, p, q, lvj, avj, [loj, hij], list(cs)]  # each row its own list, as decoded
            for ti, p, q, lvj, avj, loj, hij, cs in zip(t.tolist(), pos, quat, lv, av, lo, hi,
                                                         contacts, strict=True)]


def _contacts_per_row(others: list[str], masks: list[np.ndarray], n: int) -> list[list[str]]:
    """The others in contact at each of ``n`` rows. Contacts are intervals, so neighbouring
    rows mostly share them: each run of equal mask columns is turned into names once.
    """
    if not others:
        return [[]] * n
    m = np.array(masks, dtype=bool).reshape(len(masks), n).T  # (n, k)
    starts = np.flatnonzero(np.r_[True, np.any(m[1:] != m[:-1], axis=1)]).tolist()
    out: list[list[str]] = []
    for a, b in zip(starts, [*starts[1:], n], strict=True):
        cs = [others[i] for i in np.flatnonzero(m[a]).tolist()]
        out.extend([cs] * (b - a))
    return out


def _fill(v: Any, index: Callable[[str], TimelineIndex | None]) -> Any:
    if isinstance(v, dict):
        if len(v) == 1 and KEY in v:
            try:
                fn, tl, obj, k0, k1 = v[KEY]
                ix = index(str(tl))
                if ix is not None and obj in ix.series:
                    return rows_of(ix, str(fn), str(obj), k0, k1)
            except (ValueError, TypeError, KeyError):
                pass
            return v  # not one of ours (a query can spell any dict): left as it came
        return {k: _fill(x, index) for k, x in v.items()}
    if isinstance(v, list) and v and not isinstance(v[0], int | float):
        return [_fill(x, index) for x in v]
    return v


def expand_repeats(answers: list) -> list[dict[str, Any]]:
    """``answers`` with each whole number ``n`` ("the answer before, ``n`` more times")
    replaced by ``n`` copies of that answer (its values are atomic: a shallow copy is a
    whole one).

    Parameters
    ----------
    answers : list of dict or int
        As the worker sends them (runner.pl ``emit_answer/4``); the first item is a dict.

    Returns
    -------
    list of dict
        One dict per proof, each its own object.
    """
    out: list[dict[str, Any]] = []
    prev: dict[str, Any] = {}
    for a in answers:
        if a.__class__ is int:
            out.extend(map(dict.copy, repeat(prev, a)))  # no Python loop per copy
        else:
            out.append(a)
            prev = a
    return out


def fill_rows(answers: list[dict[str, Any]], index: Callable[[str], TimelineIndex | None]
              ) -> list[dict[str, Any]]:
    """``answers`` with every rows reference replaced by its rows."""
    return [{k: _fill(v, index) for k, v in a.items()} for a in answers]


@contextlib.contextmanager
def paused_gc() -> Iterator[None]:
    """The cyclic garbage collector paused while answers are decoded and filled in.

    Answers are millions of new lists and dicts and no cycles; each generation-0 collection
    scans the young objects, and every tenth the older generations, so with the collector on
    the time to decode and fill grows faster than the answers (the full collections walk
    everything made so far).
    """
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()
