"""Where the game server's trials run and how their episodes are stored.

:class:`TrialsAndEpisodes` is the part of ``GameServer`` that makes a connection's trial (a
``LiveTrial`` thread in the server process, or a trial in a worker of ``web.pool`` /
``web.ray_sessions``) and decides what may be stored: the disk reserve and the per-address
quota of abandoned trials, under one lock, whichever process writes the episode.
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

from taskgames.web.live import LiveTrial, NotStored

log = logging.getLogger(__name__)


def open_store(path: str):
    """Open the store at ``path``, creating it when the folder is missing or empty."""
    from taskgames.record.store import STORE_FILE, EpisodeStore

    p = Path(path)
    if (p / STORE_FILE).exists() or (p.exists() and (not p.is_dir() or any(p.iterdir()))):
        return EpisodeStore.open(p)  # raises EpisodeError naming the fix if it is no store
    return EpisodeStore.create(p)


def start_pool(config, store: str):
    """The trial workers ``config`` asks for, started and warm (None: trials in threads)."""
    if config.ray is not None:
        from taskgames.web.ray_sessions import ray_pool

        return ray_pool(config.ray, config.workers, store)
    if config.workers > 0:
        from taskgames.web.pool import WorkerPool
        from taskgames.web.worker import local_starter

        return WorkerPool(local_starter(), config.workers)
    return None


class TrialsAndEpisodes:
    """Mixin of ``GameServer``: needs ``config``, ``store``, ``pool``, ``_store_lock``,
    ``episodes_saved``, ``abandoned_stored`` and ``not_stored``.
    """

    def count_not_stored(self) -> None:
        """Count a finished trial that was not stored (disk reserve, abandoned quota)."""
        self.not_stored += 1

    def disk_full(self) -> str | None:
        """Why no more trials may be stored (the disk's reserve is reached), or None."""
        free = shutil.disk_usage(self.store.path).free
        if free >= self.config.min_free_bytes:
            return None
        return (f"the disk holding the store has {free >> 20} MiB free, under the reserve of "
                f"{self.config.min_free_bytes >> 20} MiB; free space or move --store")

    def _admit(self, status: str | None, address: str | None) -> None:
        """Raise :class:`NotStored` when an episode of ``status`` from ``address`` may not be
        stored (the disk reserve, the quota of abandoned trials); else count it. Under the
        store lock.
        """
        abandoned = status == "abandoned" and address is not None
        quota = self.config.abandoned_quota
        if abandoned and self.abandoned_stored[address] >= quota:
            raise NotStored(f"{address} has left {quota} abandoned trials already (the "
                            "quota per address); further abandoned trials are not stored")
        full = self.disk_full()
        if full is not None:
            raise NotStored(full)
        if abandoned:
            self.abandoned_stored[address] += 1

    def save(self, meta, world, contacts, inputs, address: str | None = None) -> str:
        """Add an episode to the store (called from trial threads; one writer at a time).

        Raises :class:`NotStored` when the disk reserve is reached, or for an abandoned trial
        when ``address`` has used up its quota of abandoned trials.
        """
        with self._store_lock:
            self._admit(meta.get("status"), address)
            eid = self.store.add(meta, world, contacts, inputs)
            self.episodes_saved += 1
            return eid

    def reserve_store(self, status: str | None, address: str | None) -> None:
        """A worker asks to store an episode of ``status`` (it writes it itself): raises
        :class:`NotStored` as :meth:`save` would.
        """
        with self._store_lock:
            self._admit(status, address)

    def new_trial(self, game, trial, *, address: str | None, on_end, **kw):
        """The trial of a connection: a ``LiveTrial`` thread here, or a ``RemoteTrial`` in
        a worker (``web.pool``); ``kw`` are LiveTrial's other keyword arguments.
        Raises ``PoolUnavailable`` when no worker can take it now.
        """
        if self.pool is None:
            return LiveTrial(game, trial, save=lambda *t: self.save(*t, address=address),
                             on_end=on_end, **kw)

        def ended(result: dict) -> None:
            if result.get("stored"):
                with self._store_lock:
                    self.episodes_saved += 1
            on_end(result)

        return self.pool.trial(game=game, trial=trial, store=str(self.store.path),
                               reserve=lambda status: self.reserve_store(status, address),
                               on_end=ended, **kw)
