"""The knowledge base: timelines of many episodes in SWI-Prolog, queried in a worker process.

>>> kb = KnowledgeBase.from_store("episodes/", where={"game": "pour-no-spill"})  # doctest: +SKIP
>>> kb.query("holds_tt(contacts(mug, hand), I, TL)")                             # doctest: +SKIP
[{'I': [1.0, 6.5], 'TL': 'pour-000'}, ...]

Goals and rule files are untrusted by default: they are checked against an allowlist and run
in a separate worker process under OS limits (kb/isolated.py, kb/jail.py), which is killed and
replaced when a goal outlasts its time limit or crashes it. ``isolated=False`` runs them in
this process's own SWI-Prolog engine instead: faster to start, for trusted local use only
(the same allowlist applies, but a goal that crashes the engine crashes the caller). That one
engine holds one knowledge base at a time: creating a KnowledgeBase replaces the facts of the
previous one, which loads its own facts again the next time it is queried.
"""

from __future__ import annotations

import json
import logging
import os
import queue
import shutil
import tempfile
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import pyarrow as pa

from taskgames.kb import prolog_engine as engine
from taskgames.kb.answers import expand_repeats, fill_rows, paused_gc
from taskgames.kb.body_rows import BodyRows
from taskgames.kb.errors import QueryError, check_goal, check_limit, check_timeout, read_rules_file
from taskgames.kb.facts import write_facts
from taskgames.kb.loading import LazyIndexes, compiles, save_indexes, status
from taskgames.kb.store_facts import StoreFacts, store_facts
from taskgames.record.quality import usable_where
from taskgames.timeline.config import TimelineConfig
from taskgames.timeline.index import TimelineIndex, index_from_timeline
from taskgames.timeline.rows import value_rows_from_episode
from taskgames.timeline.store import iter_store, matches  # noqa: F401 (re-exported)
from taskgames.timeline.timeline import Timeline

log = logging.getLogger(__name__)

__all__ = ["KnowledgeBase", "QueryError"]

MAX_ANSWER_CHARS = 256_000_000
"""Largest answer (JSON text) a query may return; more is a ``too_many_answers`` error."""

KEEP_INDEXES = 2000
"""Most indexes of a KB from a store held in ``kb.indexes`` at once (the oldest go first):
heads of a few kB whose series are read and held by bytes in ``kb.body_rows``."""

_generation = 0
_active: KnowledgeBase | None = None  # the KB whose facts this process's engine holds


class KnowledgeBase:
    """Timelines loaded into SWI-Prolog.

    Parameters
    ----------
    timelines : list of Timeline or TimelineIndex
        Timelines in memory, or indexes (``taskgames.timeline.index``), whose particle values
        are read from their episode's Parquet file when a query asks for them.
    rules : list of path
        Rule files (clauses only) that extend the KB, e.g. ``kb/examples/pour_rule.pl``.
    value_tolerances : dict, optional
        Dead band of the value series stored in Prolog (``facts.VALUE_TOLERANCES``).
    isolated : bool
        Run goals in a worker process under OS limits (default). ``False``: in this process,
        for trusted goals only.
    stack_mb, memory_mb : int
        The worker's Prolog stack limit (a query needing more gets a ``memory`` error) and its
        address space on top of the loaded facts.
    workers : int
        Worker processes, each with the facts loaded, that serve queries from several threads
        at once (isolated only).
    rows_by_reference : bool or None
        Send the bodies' value rows of ``simulator_value_tt`` answers as references filled in
        from the timeline indexes (one body's series read on first need, about 2 ms)
        instead of as text (``False``: the CLI, which prints them as text). None: by reference.
    rows_cache_bytes : int or None
        Most bytes of bodies' series a KB from a store holds for filling in rows (default
        ``body_rows.default_budget``: 0.25 MB per episode, at least 32 MB).
    max_answer_chars : int
        Largest answer (as JSON text) a query may return (``too_many_answers`` beyond).

    Attributes
    ----------
    timelines : dict id -> Timeline
        The timelines given as :class:`Timeline` (with their states; ``from_store(...,
        timelines=True)``); empty for a KB loaded from saved indexes.
    indexes : dict id -> TimelineIndex
        The timelines' indexes as answering needs them: complete for timelines given in
        memory; for a KB from a store, the bodies and their contacts only, read from the
        episode folder on first need (``kb.indexes[id]`` reads it too; at most
        ``KEEP_INDEXES`` held), whose ``series[body]`` is read through ``body_rows``.
    body_rows : BodyRows
        What filling in rows read from a store's indexes, held by bytes.
    load_seconds : float
        Time to write and load the facts.
    n_facts : int or None
        Facts written (None when a store's cached facts file was reused).
    truncated : bool
        Whether the last query stopped at its ``limit``.
    skipped : list of (folder name, why)
        Damaged episodes of the store that were left out (``from_store``).
    """

    def __init__(self, timelines: Iterable[Timeline | TimelineIndex], *,
                 rules: Iterable[str | Path] = (),
                 value_tolerances: Mapping[str, float] | None = None, isolated: bool = True,
                 stack_mb: int = 512, memory_mb: int = 2048,
                 max_answer_chars: int = MAX_ANSWER_CHARS, workers: int = 1,
                 rows_by_reference: bool | None = None, rows_cache_bytes: int | None = None,
                 _facts: StoreFacts | None = None, _tmp: Path | None = None) -> None:
        self.timelines: dict[str, Timeline] = {}
        self.indexes: dict[str, TimelineIndex] = LazyIndexes(self.index)
        for tl in timelines:
            if tl.id in self.indexes:
                raise ValueError(f"timeline ids must be unique, {tl.id!r} repeats")
            if isinstance(tl, Timeline):
                self.timelines[tl.id] = tl
                tl = index_from_timeline(tl, dict(value_tolerances or {}))
            self.indexes[tl.id] = tl
        self.isolated = bool(isolated)
        self.max_answer_chars = int(max_answer_chars)
        self.truncated = False
        self.rows_by_reference = rows_by_reference
        self.skipped: list[tuple[str, str]] = []
        self.rules: list[Path] = []
        self._sources: list[tuple[str, str]] = []
        self._tmp = _tmp or Path(tempfile.mkdtemp(prefix="taskgames-kb-"))
        self._owner = os.getpid()
        self._episodes: dict[str, Path] = {}
        t0 = time.perf_counter()
        if _facts is None:
            self._facts = self._tmp / "facts.pl"
            indexes = list(self.indexes.values())
            eps = indexes[0].config.eps if indexes else TimelineConfig().eps
            with open(self._facts, "w", encoding="utf-8") as fh:
                self.n_facts = write_facts(fh, indexes, eps)
            cached = False
        else:
            self._facts, cached = _facts.path, _facts.cached
            self._episodes = dict(_facts.sources)
            self.n_facts = None
        self._cached = cached
        self.body_rows = BodyRows(self._episodes, rows_cache_bytes)
        self._worker = None
        self._workers: list = []
        self._idle: queue.Queue = queue.Queue()
        if self.isolated:
            from taskgames.kb.isolated import QueryWorker

            if not isinstance(workers, int) or not 1 <= workers <= 64:
                raise ValueError(f"workers must be a whole number in [1, 64], got {workers!r}")
            self.module = "tg_q1"
            with status(_facts is not None and _facts.progress and compiles(self._facts),
                         f"loading {len(self)} timelines into Prolog (compiling the store's "
                         "facts cache, once)"):
                if cached and compiles(self._facts) and os.access(self._facts.parent, os.W_OK):
                    # Compiled by a worker of its own: one that read the text holds a third
                    # more than one that loads the .qlf, for as long as it lives.
                    w = QueryWorker(self._facts, self.module, self._rows, stack_mb=stack_mb,
                                    memory_mb=memory_mb, compile_qlf=True)
                    w._ensure_ready()
                    w.close()
                for _ in range(workers):
                    w = QueryWorker(self._facts, self.module, self._rows, stack_mb=stack_mb,
                                    memory_mb=memory_mb, compile_qlf=cached)
                    w._ensure_ready()
                    self._workers.append(w)
                    self._idle.put(w)
            self._worker = self._workers[0]
        else:
            self._activate()
        self.load_seconds = time.perf_counter() - t0
        log.debug("knowledge base: %d timelines loaded in %.3f s", len(self), self.load_seconds)
        for r in rules:
            self.load_rules(r)

    def __len__(self) -> int:
        return len(self._episodes) or len(self.indexes)  # a store's indexes: the ones read

    @property
    def ids(self) -> list[str]:
        """The timelines' ids (episode ids), in load order."""
        return list(self._episodes) or list(self.indexes)

    def index(self, tl: str) -> TimelineIndex | None:
        """The index of timeline ``tl`` (read from its episode folder on first use)."""
        index = self.indexes.get(tl)
        if index is None and tl in self._episodes:
            index = self.body_rows.view(tl)  # no file read when its head is held
            if index is not None:
                with self.body_rows.lock:  # answers are filled in by the threads that asked
                    while len(self.indexes) >= KEEP_INDEXES:
                        self.indexes.pop(next(iter(self.indexes)))
                    self.indexes[tl] = index
        return index

    def _refs(self) -> bool:
        # By reference unless told: text of every row is slower to write, send and parse than
        # reading a body's series (about 2 ms per timeline, once) and copying its arrays,
        # and at 10,000 episodes III-D's rows as text are 1 GB.
        return self.rows_by_reference is not False

    def _rows(self, fn: str, obj: str, tl: str, b: float, e: float) -> list | None:
        """Rows of an object without a series in Prolog (particles), at full resolution."""
        timeline = self.timelines.get(tl)
        if timeline is not None:
            return timeline.value_rows(fn, obj, (b, e))
        index = self.indexes.get(tl)
        if index is None or obj not in index.series:
            index = self._full_index(tl)  # a particle's data rows need its contacts too
        if index is None or index.source is None:
            return None
        return value_rows_from_episode(index.source, index, fn, obj, (b, e))

    def _full_index(self, tl: str) -> TimelineIndex | None:
        index = self.indexes.get(tl)
        if (index is not None and index.events) or tl not in self._episodes:
            return index  # complete (not one read for answers only), or in memory
        return self.body_rows.full(tl)

    def _activate(self) -> None:
        """Load this KB's facts (and rules) into this process's engine."""
        global _generation, _active
        _generation += 1
        self._generation = _generation
        _active = self
        self.module = f"tg_q{_generation}"
        engine.set_rows_provider(self._rows)
        engine.load_facts(self._facts, self.module, compile_qlf=self._cached)
        for name, source in self._sources:
            self._rules_reply(engine.load_rules(name, source, self.module))

    def close(self) -> None:
        """Stop the worker and remove the facts file (also done when garbage-collected)."""
        if os.getpid() != self._owner:  # a forked copy (process pool): not ours to remove
            return
        for w in self._workers:
            w.close()
        self._workers, self._worker = [], None
        shutil.rmtree(self._tmp, ignore_errors=True)

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 (interpreter shutdown)
            pass

    def __enter__(self) -> KnowledgeBase:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def worker_pid(self) -> int | None:
        """The worker process's id (None in-process)."""
        return self._worker.pid if self._worker is not None else None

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
                   timelines: bool = False, progress: bool = True,
                   include_flagged: bool = False, include_practice: bool = False,
                   **kw) -> KnowledgeBase:
        """From the complete episodes of a store that fit ``where`` (see :func:`matches`),
        without those with quality flags or practice trials unless ``include_flagged`` /
        ``include_practice`` (``record.quality.usable_where``).

        By default from the timeline indexes saved beside the episodes (built, with progress,
        for episodes without a fresh one): no states are held. ``timelines=True`` also builds
        every episode's full :class:`Timeline` (``kb.timelines``), for analyses that need the
        states.
        """
        where = usable_where(where, include_flagged=include_flagged,
                             include_practice=include_practice)
        if timelines:
            episodes = list(iter_store(store, where))
            kb = cls.from_episodes(episodes, rules=rules, config=config, **kw)
            save_indexes(kb, {ep.meta.get("episode_id"): getattr(ep, "path", None)
                               for ep in episodes})
            return kb
        # The KB's own folder, made first: a read-only store's facts are written there.
        tmp = Path(tempfile.mkdtemp(prefix="taskgames-kb-"))
        try:
            facts = store_facts(store, where=where, config=config, progress=progress,
                                private_dir=tmp, in_child=True)
            facts.progress = progress
            kb = cls([], rules=rules, _facts=facts, _tmp=tmp, **kw)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        kb.skipped = list(facts.skipped)
        return kb

    # --- rules and queries --------------------------------------------------------------------
    def _check(self) -> None:
        # One engine holds one knowledge base: a newer one replaced ours, so load ours again.
        if not self.isolated and self._generation != _generation:
            log.info("reloading knowledge base (%d timelines) into the Prolog engine",
                     len(self.timelines))
            self._activate()

    @staticmethod
    def _rules_reply(reply: str) -> None:
        out = json.loads(reply)
        if "error" in out:
            raise QueryError(out.get("kind", "rules"), out["error"])

    def load_rules(self, path: str | Path) -> None:
        """Add the clauses of a rule file (directives and bodies off the allowlist are
        refused; a refused file adds nothing).
        """
        name, source = read_rules_file(path)
        if self._workers:
            for w in self._workers:  # each one checks the file; all or none accept it
                w.load_rules(name, source)
        else:
            self._check()
            self._rules_reply(engine.guarded(engine.load_rules, name, source, self.module))
        self._sources.append((name, source))
        self.rules.append(Path(path))

    def query(self, goal: str, *, timeout: float = 5.0, limit: int = 100_000,
              distinct: bool = False) -> list[dict[str, Any]]:
        """Answers of a Prolog goal as a list of ``{variable: value}``.

        ``distinct`` drops repeated answers (Prolog gives one per proof: the III-C rule proves
        ``pour(mug, pancake_maker)`` once per poured particle and timeline).

        Values: numbers, atoms as str, lists as lists, other terms as their Prolog text.
        Raises :class:`QueryError` (``kind`` says which) for any bad input: a syntax error
        (with the position), a goal off the allowlist, a time-out after ``timeout`` seconds,
        too much memory, a bad ``timeout`` or ``limit``, or an error while running.
        """
        text = check_goal(goal)
        seconds = check_timeout(timeout)
        n = check_limit(limit)
        with paused_gc():
            if self._workers:
                w = self._idle.get()  # the next free worker; goals from many threads take turns
                try:
                    out = w.query(text, timeout=seconds, limit=n, distinct=bool(distinct),
                                  refs=self._refs(), max_chars=self.max_answer_chars)
                finally:
                    self._idle.put(w)
            else:
                self._check()
                out = json.loads(engine.guarded(engine.run_query, text, self.module, seconds,
                                                n, self.max_answer_chars, bool(distinct),
                                                self._refs()))
            if "error" in out:
                raise QueryError(out.get("kind", "error"), out["error"])
            self.truncated = bool(out.get("truncated"))
            answers = out["answers"]
            if out.get("repeats"):
                answers = expand_repeats(answers)
            if not out.get("refs"):  # the worker says whether it sent any rows by reference
                return answers
            return fill_rows(answers, self.index)

    def query_table(self, goal: str, **kw) -> pa.Table:
        """:meth:`query` as an Arrow table (one column per variable; nested values as JSON
        text).
        """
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
