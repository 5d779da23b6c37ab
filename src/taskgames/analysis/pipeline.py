"""From an episode store to the report: the store's players and provenance, the KB's statistics
and query-selected segments, then `write_report`.
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from taskgames.analysis.report import write_report
from taskgames.record.episode import read_meta
from taskgames.record.errors import EpisodeError

__all__ = ["store_metas", "store_players", "store_provenance", "report_from_store"]

log = logging.getLogger(__name__)


def store_metas(store) -> dict[str, dict]:
    """meta.json of every complete episode in `store`, by episode id (damaged ones are logged
    and skipped, incomplete ones skipped)."""
    store = Path(store)
    if not store.is_dir():
        raise ValueError(f"episode store {str(store)!r} is not a directory; record episodes "
                         "first with `taskgames collect --store DIR`")
    metas = {}
    for d in sorted(p for p in store.iterdir() if p.is_dir()):
        try:
            meta = read_meta(d)
        except EpisodeError as exc:
            log.warning("skipping %s: %s", d.name, exc)
            continue
        if meta.get("status") != "complete":
            continue
        metas[meta["episode_id"]] = meta
    return metas


def store_players(metas: dict[str, dict]) -> dict[str, str]:
    """episode_id -> meta.json ``player``."""
    return {eid: str(m.get("player", "")) for eid, m in metas.items()}


def store_provenance(store, metas: dict[str, dict]) -> str:
    """A few plain lines: where, how many, which versions and seeds, when."""
    if not metas:
        return f"store {store}: no complete episodes"
    games = Counter(m["game"] for m in metas.values())
    players = Counter(str(m.get("player", "?")) for m in metas.values())
    versions = Counter(
        ", ".join(f"{k} {v}" for k, v in sorted(m.get("versions", {}).items()))
        for m in metas.values()
    )
    seeds = sorted(int(m["seed"]) for m in metas.values() if "seed" in m)
    created = sorted(str(m.get("created", "")) for m in metas.values())
    lines = [
        f"store: {Path(store).resolve()}",
        f"episodes: {len(metas)} complete ("
        + ", ".join(f"{g}: {n}" for g, n in sorted(games.items())) + ")",
        "players: " + ", ".join(f"{p} ×{n}" for p, n in sorted(players.items())),
        "versions: " + "; ".join(f"{v} ×{n}" for v, n in versions.most_common()),
        f"seeds: {seeds[0]}..{seeds[-1]}" if seeds else "seeds: none recorded",
        f"recorded: {created[0]} .. {created[-1]}",
    ]
    return "\n".join(lines)


def _stats_and_segments(store) -> tuple[object, list, dict[str, str]]:
    """The per-episode statistics table, the Fig. 5 segments and the queries used, from the
    timeline/KB layer."""
    try:
        from taskgames.kb import stats as kb_stats  # noqa: F401
    except ImportError as exc:
        raise RuntimeError(
            "the statistics/query layer (taskgames.kb) is not available yet, so the report "
            "cannot be computed from a store; call taskgames.analysis.report.write_report with "
            "a stats table and segments instead"
        ) from exc
    raise RuntimeError("taskgames.kb.stats found but not wired into the report yet")


def report_from_store(
    store,
    out,
    *,
    seed: int = 0,
    extra_sections: Sequence[tuple[str, str]] = (),
) -> Path:
    """Compute everything from the episode store and write the HTML report to `out`."""
    metas = store_metas(store)
    if not metas:
        raise ValueError(f"episode store {str(store)!r} holds no complete episodes; record some "
                         "with `taskgames collect`")
    table, segments, queries = _stats_and_segments(store)
    return write_report(
        table, segments, out,
        queries=queries,
        provenance=store_provenance(store, metas),
        players=store_players(metas),
        extra_sections=extra_sections,
        seed=seed,
    )
