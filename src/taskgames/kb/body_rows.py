"""What a knowledge base from a store reads from its episodes' saved indexes to fill in
answers, held by bytes: per timeline its head (bodies, eps, the contacts between bodies), per
(timeline, body) that body's series, each read on first need (``index_files.read_rows_head``,
``read_body_series``) and kept until the budget makes it the least recently used to go.

Reading one body's series decodes bodies.parquet's body, kind, time and value columns (no
tilt angles) and converts only that body's rows, and the head reads the contacts between
bodies only: about 1 ms for the head and 2 ms for a synthetic pour's mug, against 6-7 ms for
the whole index that was read before (every series, every contact parsed). What a query over
every episode asks (the mug's rows, 73 kB per episode) is held instead of every body's (about
150 kB), so that repeated queries over 10,000 episodes are answered from memory.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import threading
from collections import OrderedDict
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np

from taskgames.timeline.index import TimelineIndex, read_index
from taskgames.timeline.index_files import INDEX_FILES, read_body_series, read_rows_head

log = logging.getLogger(__name__)

BYTES_PER_EPISODE = 256 * 1024
"""Budget of the cache per episode of the store. A loaded KB holds about 0.44 MB per episode
(its facts in the worker, the ids and folders here) and the goal is at most 1 MB per episode:
a quarter MB more keeps it near 0.7 MB when full. It holds a head (a few kB) and two bodies'
series of a synthetic pour (about 72 kB each: the mug and the hand) in every episode, and
III-D and IV-A ask for the mug's alone."""

MIN_BYTES = 32 * 1024 * 1024
"""Budget of a small store's cache (a few episodes): no single episode's rows come near it."""

FULL_KEEP = 8
"""Complete indexes kept for particles' rows (their contacts with every body), read by
queries that walk the particles of one timeline after the other."""

_ARRAY = 112  # bytes an ndarray object costs besides its data (sys.getsizeof(np.zeros(0)))
_ENTRY = 400  # a key tuple, an OrderedDict node and a tuple of two arrays, about


def default_budget(n_episodes: int) -> int:
    """The cache's budget in bytes for a store of ``n_episodes`` episodes."""
    return max(MIN_BYTES, BYTES_PER_EPISODE * int(n_episodes))


def _nbytes(value: TimelineIndex | tuple[np.ndarray, np.ndarray]) -> int:
    """Bytes held by a cached head or series (their arrays' data and objects, estimated)."""
    if isinstance(value, tuple):
        return _ENTRY + sum(_ARRAY + a.nbytes for a in value)
    # A head: a dataclass, its config and tolerances, the body names, and per contacts
    # fluent a key, an IntervalSet and its two arrays (tracemalloc: 4.6 kB for a synthetic
    # pour's head with its 3 fluents, 73.4 kB for its mug's series, as estimated).
    return 2700 + sum(_ENTRY + 2 * _ARRAY + iv.begins.nbytes + iv.ends.nbytes
                      for iv in value.fluents.values())


class _Series(Mapping):
    """``body -> (times, values)`` of one timeline, read through the cache: ``in`` says
    whether the index lists the body (no read), ``[body]`` reads its series on first need
    (KeyError when it cannot be read).
    """

    def __init__(self, cache: BodyRows, tl: str, bodies: tuple[str, ...]) -> None:
        self._cache, self._tl, self._bodies = cache, tl, bodies

    def __contains__(self, body: object) -> bool:
        return body in self._bodies

    def __getitem__(self, body: str) -> tuple[np.ndarray, np.ndarray]:
        value = self._cache.series(self._tl, body) if body in self._bodies else None
        if value is None:
            raise KeyError(body)
        return value

    def __iter__(self) -> Iterator[str]:
        return iter(self._bodies)

    def __len__(self) -> int:
        return len(self._bodies)


class BodyRows:
    """Heads and bodies' series of a store's timelines, read on first need, held by bytes.

    Parameters
    ----------
    episodes : mapping id -> Path
        The timelines' episode folders (``StoreFacts.sources``).
    budget : int, optional
        Bytes held at most (estimated from the arrays, see ``_nbytes``); default
        :func:`default_budget` of the number of episodes.

    Attributes
    ----------
    nbytes : int
        Bytes held now.
    reads : int
        Index files read so far (a head, a series), for tests and measurements.
    lock : threading.RLock
        Held while the cache (and the KB's ``indexes``) change: answers are filled in by the
        threads that asked.
    """

    def __init__(self, episodes: Mapping[str, Path], budget: int | None = None) -> None:
        self._episodes = episodes
        self.budget = int(default_budget(len(episodes)) if budget is None else budget)
        self.nbytes = 0
        self.reads = 0
        self.lock = threading.RLock()
        self._items: OrderedDict[tuple[str, str | None], tuple[object, int]] = OrderedDict()
        self._failed: dict[tuple[str, str | None], tuple] = {}
        self._full: OrderedDict[str, TimelineIndex] = OrderedDict()

    def __len__(self) -> int:
        return len(self._items)

    def _files(self, tl: str) -> tuple:
        """The index files' (mtime, size) now: a damaged one is read again once changed."""
        out = []
        for name in INDEX_FILES:
            try:
                st = os.stat(self._episodes[tl] / name)
                out.append((st.st_mtime_ns, st.st_size))
            except OSError:
                out.append(None)
        return tuple(out)

    def _get(self, key: tuple[str, str | None], read):
        with self.lock:
            hit = self._items.get(key)
            if hit is not None:
                self._items.move_to_end(key)
                return hit[0]
            if key in self._failed and self._failed[key] == self._files(key[0]):
                return None  # warned about once; the same damaged files answer the same
        value = read()  # outside the lock: threads asking for other timelines read at once
        with self.lock:
            self.reads += 1
            if value is None:
                self._failed[key] = self._files(key[0])
                return None
            self._failed.pop(key, None)
            if key not in self._items:
                size = _nbytes(value)
                self._items[key] = (value, size)
                self.nbytes += size
                while self.nbytes > self.budget and self._items:
                    self.nbytes -= self._items.popitem(last=False)[1][1]
        return value

    def head(self, tl: str) -> TimelineIndex | None:
        """Timeline ``tl``'s head (``read_rows_head``), or None (unknown, or unreadable)."""
        if tl not in self._episodes:
            return None
        return self._get((tl, None), lambda: read_rows_head(self._episodes[tl]))

    def series(self, tl: str, body: str) -> tuple[np.ndarray, np.ndarray] | None:
        """``(times (n,), values (n, 19))`` of ``body`` in ``tl``, or None (with a warning
        the first time: not in the index, or its files unreadable).
        """
        head = self.head(tl)
        if head is None or body not in head.bodies:
            return None
        return self._get((tl, body), lambda: read_body_series(head.source, body, head.stamp))

    def view(self, tl: str) -> TimelineIndex | None:
        """``tl``'s head as a :class:`TimelineIndex` whose ``series`` reads each body through
        the cache (what ``answers.rows_of`` and ``TimelineIndex.segment`` need).
        """
        head = self.head(tl)
        if head is None:
            return None
        return dataclasses.replace(head, series=_Series(self, tl, head.bodies))

    def full(self, tl: str) -> TimelineIndex | None:
        """``tl``'s complete index (``read_index``), the last :data:`FULL_KEEP` kept."""
        with self.lock:
            index = self._full.pop(tl, None)
        if index is None and tl in self._episodes:
            index = read_index(self._episodes[tl])
        if index is not None:
            with self.lock:
                self._full[tl] = index
                while len(self._full) > FULL_KEEP:
                    self._full.popitem(last=False)
        return index
