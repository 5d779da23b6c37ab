"""The knowledge base: timelines of many episodes in SWI-Prolog (pyswip), queried sandboxed.

>>> kb = KnowledgeBase.from_store("episodes/", where={"game": "pour-no-spill"})  # doctest: +SKIP
>>> kb.query("holds_tt(contacts(mug, hand), I, TL)")                             # doctest: +SKIP
[{'I': [1.0, 6.5], 'TL': 'pour-000'}, ...]

One SWI-Prolog engine lives in the process (pyswip) and holds one knowledge base at a time:
creating a KnowledgeBase replaces the facts of the previous one, which loads its own facts
again (``load_seconds``) the next time it is queried.
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import pyarrow as pa

from taskgames.kb.facts import write_facts
from taskgames.timeline.config import TimelineConfig
from taskgames.timeline.store import iter_store, matches  # noqa: F401 (re-exported)
from taskgames.timeline.timeline import Timeline

log = logging.getLogger(__name__)

_LIB = Path(__file__).with_name("taskgames.pl")
_engine = None
_generation = 0
_active: KnowledgeBase | None = None  # the KB whose facts the engine holds


class QueryError(Exception):
    """A query or rule file was refused or failed; ``kind`` says how (syntax, sandbox, timeout,
    unknown_predicate, instantiation, type, domain, rules, error)."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind
        self.message = message


def _prolog():
    global _engine
    if _engine is None:
        from pyswip import Prolog, registerForeign

        _engine = Prolog()
        list(_engine.query(f"use_module({_quote(str(_LIB))})"))
        registerForeign(tg_py_rows)
    return _engine


def tg_py_rows(fn, obj, tl, b, e, out) -> bool:
    """Foreign predicate ``tg_py_rows(+Fn, +Obj, +TL, +B, +E, -Rows)``: the values of an
    object without a series in Prolog (a particle), from the active KB's numpy arrays."""
    kb = _active
    try:
        timeline = kb.timelines[str(tl)]
        rows = timeline.value_rows(str(fn), str(obj), (float(b), float(e)))
    except (AttributeError, KeyError, ValueError, TypeError):
        return False
    out.unify(rows)  # pyswip's unify returns None
    return True


tg_py_rows.arity = 6


def _quote(s: str) -> str:
    return "'" + s.replace("\\", "\\\\").replace("'", "\\'").replace("\n", "\\n") + "'"


def _text(v: Any) -> str:
    return v.decode("utf-8") if isinstance(v, bytes) else str(v)


class KnowledgeBase:
    """Timelines loaded into SWI-Prolog.

    Parameters
    ----------
    timelines : list of Timeline
    rules : list of path
        Rule files (clauses only) that extend the KB, e.g. ``kb/examples/pour_rule.pl``.
    value_tolerances : dict, optional
        Dead band of the value series stored in Prolog (``facts.VALUE_TOLERANCES``).

    Attributes
    ----------
    timelines : dict id -> Timeline
    load_seconds : float
        Time to write and load the facts.
    n_facts : int
    """

    def __init__(self, timelines: list[Timeline], *, rules: Iterable[str | Path] = (),
                 value_tolerances: Mapping[str, float] | None = None) -> None:
        ids = [tl.id for tl in timelines]
        if len(set(ids)) != len(ids):
            dup = sorted({i for i in ids if ids.count(i) > 1})
            raise ValueError(f"timeline ids must be unique, these repeat: {dup[:5]}")
        self.timelines = {tl.id: tl for tl in timelines}
        self._tolerances = dict(value_tolerances or {})
        self.rules: list[Path] = []
        self._activate()
        for r in rules:
            self.load_rules(r)

    def _activate(self) -> None:
        """Load this KB's facts (and rules) into the engine, replacing whatever is there."""
        global _generation, _active
        timelines = list(self.timelines.values())
        eps = timelines[0].config.eps if timelines else TimelineConfig().eps
        pl = _prolog()
        _generation += 1
        self._generation = _generation
        _active = self
        self.module = f"tg_q{_generation}"
        t0 = time.perf_counter()
        list(pl.query("tg_kb:tg_reset"))
        fd, path = tempfile.mkstemp(suffix=".pl", prefix="taskgames-kb-")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                self.n_facts = write_facts(fh, timelines, eps, self._tolerances)
            list(pl.query(f"tg_kb:tg_load_facts({_quote(path)})"))
        finally:
            os.unlink(path)
        list(pl.query(f"tg_kb:tg_new_module({self.module})"))
        self.load_seconds = time.perf_counter() - t0
        for r in self.rules:
            self._load_rules(r)
        log.debug("knowledge base %s: %d timelines, %d facts in %.3f s", self.module,
                  len(timelines), self.n_facts, self.load_seconds)

    # --- construction -------------------------------------------------------------------------
    @classmethod
    def from_episodes(cls, episodes: Iterable, *, rules: Iterable[str | Path] = (),
                      config: TimelineConfig | None = None, **kw) -> KnowledgeBase:
        """From Episode-like objects (``meta``, ``world``, ``contacts``, optional ``inputs``)."""
        return cls([Timeline.from_episode(ep, config=config) for ep in episodes], rules=rules,
                   **kw)

    @classmethod
    def from_store(cls, store, *, where: Mapping[str, Any] | None = None,
                   rules: Iterable[str | Path] = (), config: TimelineConfig | None = None,
                   **kw) -> KnowledgeBase:
        """From the complete episodes of a store that fit ``where`` (see :func:`matches`)."""
        return cls.from_episodes(iter_store(store, where), rules=rules, config=config, **kw)

    # --- rules and queries --------------------------------------------------------------------
    def _check(self) -> None:
        # One engine holds one knowledge base: a newer one replaced ours, so load ours again.
        if self._generation != _generation:
            log.info("reloading knowledge base (%d timelines) into the Prolog engine",
                     len(self.timelines))
            self._activate()

    def load_rules(self, path: str | Path) -> None:
        """Add the clauses of a rule file (directives and unsafe bodies are refused)."""
        self._check()
        p = Path(path)
        if not p.is_file():
            raise ValueError(f"rule file {str(p)!r} does not exist; pass a .pl file of clauses")
        self._load_rules(p)
        self.rules.append(p)

    def _load_rules(self, p: Path) -> None:
        res = list(_prolog().query(
            f"tg_kb:tg_load_rules_json({_quote(str(p.resolve()))}, {self.module}, J)"))
        out = json.loads(_text(res[0]["J"])) if res else {"error": "rule loader failed"}
        if "error" in out:
            raise QueryError(out.get("kind", "rules"), out["error"])

    def query(self, goal: str, *, timeout: float = 5.0, limit: int = 100_000,
              distinct: bool = False) -> list[dict[str, Any]]:
        """Answers of a Prolog goal as a list of ``{variable: value}``.

        ``distinct`` drops repeated answers (Prolog gives one per proof: the III-C rule proves
        ``pour(mug, pancake_maker)`` once per poured particle and timeline).

        Values: numbers, atoms as str, lists as lists, other terms as their Prolog text.
        Raises :class:`QueryError` for a syntax error (with the position), a goal refused by
        the sandbox, a time-out after ``timeout`` seconds, or an error while running.
        """
        self._check()
        if not isinstance(goal, str) or not goal.strip():
            raise QueryError("syntax", f"a query must be a non-empty goal text, got {goal!r}")
        if not timeout > 0:
            raise ValueError(f"timeout must be > 0 seconds, got {timeout!r}")
        text = goal.strip()
        if text.endswith("."):
            text = text[:-1]
        call = (f"tg_kb:tg_query({_quote(text)}, {self.module}, {float(timeout)!r}, "
                f"{int(limit)}, J)")
        res = list(_prolog().query(call))
        if not res:
            raise QueryError("error", f"the query runner failed on {goal!r}")
        out = json.loads(_text(res[0]["J"]))
        if "error" in out:
            raise QueryError(out.get("kind", "error"), out["error"])
        self.truncated = bool(out.get("truncated"))
        answers = out["answers"]
        if distinct:
            seen: set[str] = set()
            keep = []
            for a in answers:
                k = json.dumps(a, sort_keys=True)
                if k not in seen:
                    seen.add(k)
                    keep.append(a)
            answers = keep
        return answers

    def query_table(self, goal: str, **kw) -> pa.Table:
        """:meth:`query` as an Arrow table (one column per variable; nested values as JSON
        text)."""
        rows = self.query(goal, **kw)
        if not rows:
            return pa.table({})
        cols = {}
        for k in rows[0]:
            vals = [r.get(k) for r in rows]
            if any(isinstance(v, list | dict) for v in vals):
                vals = [json.dumps(v) for v in vals]
            cols[k] = pa.array(vals)
        return pa.table(cols)
