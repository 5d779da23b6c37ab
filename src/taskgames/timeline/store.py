"""Episodes of a store, filtered by game and condition (``--where k=v``)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any


def matches(meta: Mapping[str, Any], where: Mapping[str, Any] | None) -> bool:
    """Whether an episode's meta fits ``where`` (keys of meta or of meta['condition'];
    values compared as text, so ``{"viscosity": "3"}`` matches 3)."""
    from taskgames.record.store import meta_matches

    return all(meta_matches(meta, k, want) for k, want in (where or {}).items())


def iter_store(store, where: Mapping[str, Any] | None = None) -> Iterable:
    """Episodes of a store (an EpisodeStore, or a folder of episode folders) that fit
    ``where``, in id order."""
    from taskgames.record.episode import read_episode, read_meta

    if hasattr(store, "list") and hasattr(store, "get"):
        for item in store.list():
            eid = item if isinstance(item, str) else getattr(item, "episode_id", None) or \
                item["episode_id"]
            meta = item if isinstance(item, dict) else store.meta(eid)
            if meta.get("status", "complete") == "complete" and matches(meta, where):
                yield store.get(eid)
        return
    root = Path(store)
    if not root.is_dir():
        raise ValueError(f"no episode store at {str(root)!r}; pass the folder given to "
                         "`taskgames collect --store`")
    for d in sorted(p for p in root.iterdir() if (p / "meta.json").is_file()):
        meta = read_meta(d)
        if meta.get("status", "complete") == "complete" and matches(meta, where):
            yield read_episode(d)
