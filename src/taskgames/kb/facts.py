"""Timeline indexes as Prolog facts, written to one text file that the KB loads in one call.

Facts come from :class:`~taskgames.timeline.index.TimelineIndex` (intervals, events and the
thinned body series saved beside each episode), never from the raw states. Value series of
the bodies (not the particles) go in as compact terms ``t(T1, ..., TN)`` and ``d(...)`` (19
numbers per state) read by ``arg/3``. The index thinned them already: a row is kept when a
value enters a new cell of a grid of ``VALUE_TOLERANCES``, so 1 kHz on-change logs stay small
and sample-and-hold reproduces every logged state to within those tolerances. The Python API
and the particles' rows (read from Parquet on demand) serve full resolution.
"""

from __future__ import annotations

import functools
import itertools
import re
from collections.abc import Callable, Iterable
from typing import Any, TextIO

import numpy as np

from taskgames.timeline.index import TimelineIndex
from taskgames.timeline.thin import VALUE_TOLERANCES  # noqa: F401 (re-exported)

_BARE = re.compile(r"[a-z][a-zA-Z0-9_]*\Z")
_RESERVED = {"is", "mod", "rem", "xor", "rdiv", "div", "dynamic", "discontiguous",
             "initialization", "table", "as"}


@functools.lru_cache(maxsize=65536)
def _atom(s: str) -> str:
    if _BARE.match(s) and s not in _RESERVED:
        return s
    return "'" + _CONTROL.sub(_escape, s.replace("\\", "\\\\").replace("'", "\\'")) + "'"


_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def _escape(m: re.Match) -> str:
    # Control characters (a participant id may hold anything) as \xHH\ escapes: the facts
    # file is read by Prolog, and a raw NUL or newline would end the load.
    return f"\\x{ord(m.group()):x}\\"


def atom(s: Any) -> str:
    """``s`` as a Prolog atom (quoted when needed)."""
    return _atom(str(s))


def value(v: Any) -> str:
    """A JSON-like Python value as a Prolog term (None -> null, dict -> [k=v, ...])."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v) if np.isfinite(v) else "null"
    if isinstance(v, dict):
        return "[" + ",".join(f"{atom(k)}={value(x)}" for k, x in v.items()) + "]"
    if isinstance(v, list | tuple):
        return "[" + ",".join(value(x) for x in v) + "]"
    return atom(v)


def _micro(a: np.ndarray, what: str) -> str:
    """Values rounded to 6 decimals as integers in millionths (``mu/3`` in taskgames.pl
    divides them back exactly): a third of the size of the float text, and small integers
    are stored inline by Prolog.
    """
    a = np.asarray(a, np.float64).reshape(-1)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what} holds a value that is not finite; the episode is damaged")
    return ",".join(map(str, np.rint(a * 1e6).astype(np.int64).tolist()))


def _nums(a: np.ndarray, digits: int | None = None) -> str:
    a = np.asarray(a, np.float64)
    if digits is not None:
        a = np.round(a, digits)
    return ",".join(map(repr, a.reshape(-1).tolist()))


def _particle_in(tl: TimelineIndex) -> dict[str, list[tuple]]:
    """``{particle: [in/2 fluent key, ...]}`` of one timeline, in the fluents' order."""
    particles = {n for n, o in tl.objects.items() if o.get("type") == "particle"}
    out: dict[str, list[tuple]] = {}
    for key in tl.fluents:
        if key[0] == "in" and len(key) == 3 and key[1] in particles:
            out.setdefault(key[1], []).append(key)
    return out


def _fluent_facts(pred: str, key: tuple, t: str, iv) -> list[str]:
    """One ``pred(Name, Args..., TL, Begin, End)`` fact per interval of ``iv``."""
    head = f"{pred}({atom(key[0])},{','.join(atom(a) for a in key[1:])},{t},"
    return [f"{head}{b!r},{e!r})" for b, e in zip(iv.begins.tolist(), iv.ends.tolist(),
                                                 strict=True)]


def timeline_facts(tl: TimelineIndex, skip: frozenset | set = frozenset()) -> list[str]:
    """The facts of one timeline index, one Prolog term per string; fluents whose key is in
    ``skip`` are left out (written elsewhere).
    """
    t = atom(tl.id)
    m = tl.meta
    out = [f"tl_info({t},{atom(m.get('game', ''))},{value(m.get('condition', {}))},"
           f"{value(m.get('trial'))},{tl.t_begin!r},{tl.t_end!r})"]
    particles = []
    for name, o in tl.objects.items():
        if o.get("type") == "particle":
            particles.append(atom(name))
        else:
            out.append(f"tl_object({t},{atom(name)},{atom(o.get('type', 'unknown'))})")
    if particles:  # hundreds of them: one fact per timeline
        out.append(f"tl_particles({t},[{','.join(particles)}])")
    for key, iv in tl.fluents.items():
        if key not in skip:
            out.extend(_fluent_facts("fl2" if len(key) == 3 else "fl1", key, t, iv))
    for key, iv in tl.events.items():
        out.extend(_fluent_facts("ev2", key, t, iv))
    bodies = set(tl.bodies)
    for name in tl.bodies:
        times, X = tl.series[name]
        n, body = times.size, atom(name)
        out.append(f"series_n({t},{body},{n})")
        out.append(f"series_({t},{body},{n},t({_nums(times)}),"
                   f"d({_micro(X, f'the series of {name} in {tl.id}')}))")
        ttimes, ang, top = tl.tilts[name]
        head = f"{t},{body},{ttimes.size},{float(top)!r}"
        out.append(f"tilt_n({head})")
        out.append(f"tilt_({head},t({_nums(ttimes)}),a({_micro(ang, f'the tilt of {name}')}))")
    for key, iv in tl.fluents.items():
        if key[0] != "contacts" or key[1] not in bodies or key[2] not in bodies:
            continue
        for a, b in ((key[1], key[2]), (key[2], key[1])):
            head = f"bcontact({t},{atom(a)},{atom(b)},"
            out.extend(f"{head}{x!r},{y!r})" for x, y in zip(iv.begins.tolist(),
                                                             iv.ends.tolist(), strict=True))
    return out


def global_facts(timelines: list[TimelineIndex], eps: float) -> list[str]:
    """hasType/partOf facts over all timelines (each once) and the time tolerance."""
    types: set[tuple[str, str]] = set()
    parts: set[tuple[str, str]] = set()
    names: set[tuple[str, str]] = set()
    for tl in timelines:
        names.update(("fl_name" if len(k) == 3 else "fl1_name", k[0]) for k in tl.fluents)
        names.update(("ev_name", k[0]) for k in tl.events)
        for name, o in tl.objects.items():
            types.add((name, str(o.get("type", "unknown"))))
            if o.get("part_of"):
                parts.add((name, str(o["part_of"])))
            for member in o.get("members", []) if o.get("type") == "liquid" else []:
                parts.add((str(member), name))
    out = [f"eps_({float(eps)!r})"] + [f"{p}({atom(n)})" for p, n in sorted(names)]
    out += [f"has_type_({atom(n)},{atom(k)})" for n, k in sorted(types)]
    out += [f"part_of_({atom(p)},{atom(w)})" for p, w in sorted(parts)]
    return out


FACT_PREDICATES = ("tl_info/6", "tl_object/3", "tl_particles/2", "has_type_/2", "part_of_/2",
                   "fl2/6", "fl1/5", "ev2/6", "bcontact/5", "series_n/3", "series_/5",
                   "tilt_n/4", "tilt_/6", "eps_/1", "fl_name/1", "fl1_name/1", "ev_name/1")
"""What a facts file defines (declared dynamic: a predicate without facts is still known)."""

FACTS_FORMAT = 4
"""Bumped whenever the facts a file holds change shape (cached facts files carry it)."""


def write_facts(fh: TextIO, timelines: list[TimelineIndex], eps: float,
                each: Callable[[Iterable], Iterable] | None = None) -> int:
    """Write the facts of ``timelines`` to ``fh`` as a clause file the KB loads into its
    module (``tg_load_facts/1``); returns the number of facts. ``each`` wraps the loop over
    the timelines (a progress bar).
    """
    preds = ", ".join(FACT_PREDICATES)
    fh.write(f"% taskgames facts, format {FACTS_FORMAT}: generated, do not edit.\n"
             f":- dynamic {preds}.\n:- discontiguous {preds}.\n")
    # The particles' in/2 intervals go last, particle by particle: the pour rule walks one
    # particle's intervals over every timeline, and clauses lie in memory in the order they
    # are loaded, so this walk is sequential; timeline by timeline it jumped a whole
    # timeline's facts per clause and, past the caches, grew faster than the store.
    by_particle: dict[str, list[tuple[TimelineIndex, list[tuple]]]] = {}

    def per_timeline(tl: TimelineIndex) -> list[str]:
        held = _particle_in(tl)
        for p, keys in held.items():
            by_particle.setdefault(p, []).append((tl, keys))
        return timeline_facts(tl, {k for keys in held.values() for k in keys})

    def particle_in() -> Iterable[list[str]]:
        for groups in by_particle.values():
            yield [f for tl, keys in groups for k in keys
                   for f in _fluent_facts("fl2", k, atom(tl.id), tl.fluents[k])]

    n = 0
    loop = (each or iter)(timelines)
    for terms in itertools.chain([global_facts(timelines, eps)],
                                 (per_timeline(tl) for tl in loop), particle_in()):
        fh.write(".\n".join(terms))
        if terms:
            fh.write(".\n")
        n += len(terms)
    return n
