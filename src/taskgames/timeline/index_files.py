"""A :class:`TimelineIndex` saved beside its episode, crash-safe, and read back only when fresh.

Files in the episode folder (next to meta.json and the tables)::

    timeline.parquet   fluents and events: kind ('fluent'|'event'), name, a1, a2, begin, end
                       (a key with no interval is one row with null begin/end)
    bodies.parquet     thinned body series: body, kind ('series'|'tilt'), time, the 19 value
                       columns pos_x .. bbox_max_z (series rows), angle (tilt rows)
    timeline.json      id, t_begin, t_end, bodies, largest tilts, config, tolerances, stamp

Each file is written to a hidden temporary name in the same folder, fsynced and renamed into
place; timeline.json goes last, and both Parquet files carry the stamp in their metadata, so an
index is valid only when all three agree with the stamp computed now (``episode_stamp``). A
crash leaves at most a stale or partial index (rebuilt on next use) and hidden ``.*.tmp`` files
(never read, removed by the next write).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import re
import secrets
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from taskgames.record.episode import fsync_dir, read_meta
from taskgames.record.errors import EpisodeError
from taskgames.record.parquet_io import write_table
from taskgames.record.store import process_alive
from taskgames.timeline.config import TimelineConfig
from taskgames.timeline.index_build import (
    DROPPED_META,
    INDEX_VERSION,
    SERIES_FIELDS,
    TimelineIndex,
    episode_stamp,
)
from taskgames.timeline.intervals import IntervalSet
from taskgames.timeline.thin import band

log = logging.getLogger(__name__)

INDEX_FILE = "timeline.json"
INTERVALS_FILE = "timeline.parquet"
BODIES_FILE = "bodies.parquet"
INDEX_FILES = (INTERVALS_FILE, BODIES_FILE, INDEX_FILE)
"""Files of an index, in the order they are written (the stamp file last)."""
INDEX_FORMAT = "taskgames-timeline-index"
_STAMP_KEY = b"taskgames.index.stamp"
_TMP = re.compile(r"^\.(?:timeline\.json|timeline\.parquet|bodies\.parquet)\.(\d+)\."
                  r"[0-9a-f]{8}\.tmp$")
_AXES = {"quat": "wxyz"}
VALUE_COLUMNS = tuple(f"{f}_{a}" for f in SERIES_FIELDS for a in _AXES.get(f, "xyz"))
"""The 19 value columns of bodies.parquet."""

_S = pa.string()
_F = pa.float64()
INTERVALS_SCHEMA = pa.schema([("kind", _S), ("name", _S), ("a1", _S), ("a2", _S),
                              ("begin", _F), ("end", _F)])
BODIES_SCHEMA = pa.schema([("body", _S), ("kind", _S), ("time", _F)]
                          + [(c, _F) for c in VALUE_COLUMNS] + [("angle", _F)])


class _Damaged(Exception):
    """A file of an index that cannot be used (names the file)."""


# --- writing ------------------------------------------------------------------------------
def _intervals_table(index: TimelineIndex) -> pa.Table:
    cols: dict[str, list] = {n: [] for n in INTERVALS_SCHEMA.names}
    for kind, d in (("fluent", index.fluents), ("event", index.events)):
        for key, iv in d.items():
            if not 1 <= len(key) - 1 <= 2:
                raise ValueError(f"{kind} key {key!r} has {len(key) - 1} arguments; the index "
                                 "stores 1 or 2 (bump INDEX_VERSION and extend timeline.parquet)")
            n = max(len(iv), 1)  # a key without intervals is kept as one null row
            cols["kind"] += [kind] * n
            cols["name"] += [key[0]] * n
            cols["a1"] += [key[1]] * n
            cols["a2"] += [key[2] if len(key) > 2 else None] * n
            cols["begin"] += iv.begins.tolist() if len(iv) else [None]
            cols["end"] += iv.ends.tolist() if len(iv) else [None]
    return pa.Table.from_pydict(cols, schema=INTERVALS_SCHEMA)


def _bodies_table(index: TimelineIndex) -> pa.Table:
    parts = []
    for b in index.bodies:
        t, v = index.series[b]
        tt, a, _ = index.tilts[b]
        n, m = t.size, tt.size
        cols: dict[str, Any] = {"body": [b] * (n + m), "kind": ["series"] * n + ["tilt"] * m,
                                "time": np.concatenate([t, tt])}
        for j, c in enumerate(VALUE_COLUMNS):
            cols[c] = pa.array(np.concatenate([v[:, j], np.zeros(m)]), _F,
                               mask=np.arange(n + m) >= n)
        cols["angle"] = pa.array(np.concatenate([np.zeros(n), a]), _F,
                                 mask=np.arange(n + m) < n)
        parts.append(pa.Table.from_pydict(cols, schema=BODIES_SCHEMA))
    return pa.concat_tables(parts) if parts else BODIES_SCHEMA.empty_table()


def _tmp_name(directory: Path, name: str) -> Path:
    return directory / f".{name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"


def _clean_leftovers(directory: Path) -> None:
    """Remove temporary files of index writes that died (their process no longer runs)."""
    for p in directory.iterdir():
        m = _TMP.match(p.name)
        if m and (int(m.group(1)) == os.getpid() or not process_alive(int(m.group(1)))):
            p.unlink(missing_ok=True)


def write_index(episode_dir: str | Path, index: TimelineIndex) -> TimelineIndex:
    """Save ``index`` beside the episode in ``episode_dir`` (atomically, stamp file last).

    The stamp is computed now from the episode's files and ``index.config`` /
    ``index.tolerances``. Returns the index with ``source`` and ``stamp`` set. Raises
    ``OSError`` when the folder cannot be written (the episode itself is never touched).
    """
    d = Path(episode_dir)
    stamp = episode_stamp(d, index.config, index.tolerances)
    _clean_leftovers(d)
    meta = {_STAMP_KEY: stamp.encode()}
    tables = {INTERVALS_FILE: _intervals_table(index), BODIES_FILE: _bodies_table(index)}
    sizes = {}
    for name, table in tables.items():
        tmp = _tmp_name(d, name)
        try:
            sizes[name] = write_table(table.replace_schema_metadata(meta), tmp)
            os.replace(tmp, d / name)
        finally:
            tmp.unlink(missing_ok=True)
    info = {"format": INDEX_FORMAT, "index_version": INDEX_VERSION, "stamp": stamp,
            "episode_id": index.id, "t_begin": index.t_begin, "t_end": index.t_end,
            "bodies": list(index.bodies),
            "max_tilt": {b: index.tilts[b][2] for b in index.bodies},
            "config": dataclasses.asdict(index.config), "tolerances": index.tolerances,
            "files": sizes}
    tmp = _tmp_name(d, INDEX_FILE)
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(info, fh, indent=1, allow_nan=False)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, d / INDEX_FILE)
    finally:
        tmp.unlink(missing_ok=True)
    fsync_dir(d)
    return dataclasses.replace(index, source=d, stamp=stamp)


# --- reading ------------------------------------------------------------------------------
def read_index_stamp(episode_dir: str | Path) -> str | None:
    """The stamp a saved index carries (only timeline.json is read), or None."""
    try:
        info = json.loads((Path(episode_dir) / INDEX_FILE).read_text(encoding="utf-8"))
        return str(info["stamp"]) if isinstance(info, dict) else None
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _read_parquet(path: Path, schema: pa.Schema, stamp: str) -> pa.Table:
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as exc:
        raise _Damaged(f"{path}: cannot be read as Parquet ({exc})") from exc
    if not table.schema.equals(schema, check_metadata=False):
        raise _Damaged(f"{path}: columns {table.schema.names} are not the index's "
                       f"{schema.names}")
    have = (table.schema.metadata or {}).get(_STAMP_KEY, b"").decode(errors="replace")
    if have != stamp:
        # Written by another (or an interrupted) indexing run than timeline.json.
        raise _Damaged(f"{path}: stamp does not match {INDEX_FILE} (interrupted write?)")
    return table


def _intervals(table: pa.Table, path: Path) -> tuple[dict, dict]:
    kind = table.column("kind").to_pylist()
    name = table.column("name").to_pylist()
    a1 = table.column("a1").to_pylist()
    a2 = table.column("a2").to_pylist()
    begin = table.column("begin").to_numpy(zero_copy_only=False).astype(np.float64)
    end = table.column("end").to_numpy(zero_copy_only=False).astype(np.float64)
    out: dict[str, dict] = {"fluent": {}, "event": {}}
    n = len(kind)
    i = 0
    while i < n:
        j = i + 1
        row = (kind[i], name[i], a1[i], a2[i])
        while j < n and (kind[j], name[j], a1[j], a2[j]) == row:
            j += 1
        if row[0] not in out or row[1] is None or row[2] is None:
            raise _Damaged(f"{path}: row {i} has kind {row[0]!r}, name {row[1]!r}, a1 "
                           f"{row[2]!r}")
        key = tuple(sys.intern(s) for s in row[1:] if s is not None)
        if np.isnan(begin[i]):  # the null row of a key that never holds
            iv = IntervalSet._raw(np.zeros(0), np.zeros(0))
        else:
            iv = IntervalSet._raw(begin[i:j], end[i:j])
        out[row[0]][key] = iv
        i = j
    return out["fluent"], out["event"]


def _bodies(table: pa.Table, path: Path, bodies: list[str], max_tilt: dict[str, float]):
    body = np.asarray(table.column("body").to_pylist(), dtype=object)
    is_tilt = np.asarray(table.column("kind").to_pylist(), dtype=object) == "tilt"
    time = table.column("time").to_numpy()
    V = np.stack([table.column(c).to_numpy(zero_copy_only=False) for c in VALUE_COLUMNS],
                 axis=1) if table.num_rows else np.zeros((0, 19))
    angle = table.column("angle").to_numpy(zero_copy_only=False)
    series, tilts = {}, {}
    for b in bodies:
        s = (body == b) & ~is_tilt
        t = (body == b) & is_tilt
        if not s.any() or not t.any():
            raise _Damaged(f"{path}: body {b!r} (from {INDEX_FILE}) has no series or tilt "
                           "rows")
        series[b] = (time[s].copy(), np.ascontiguousarray(V[s], dtype=np.float64))
        tilts[b] = (time[t].copy(), angle[t].astype(np.float64), float(max_tilt[b]))
    return series, tilts


def _read_checked(path: Path, schema: pa.Schema, stamp: str,
                  columns: list[str] | None = None) -> pa.Table:
    """``columns`` of an index's Parquet file, once its footer has ``schema``'s columns and
    ``stamp`` (one open, one thread: the files are small and a KB may serve many threads).
    """
    try:
        with pq.ParquetFile(path) as f:
            have = f.schema_arrow
            if not have.equals(schema, check_metadata=False):
                raise _Damaged(f"{path}: columns {have.names} are not the index's "
                               f"{schema.names}")
            if (have.metadata or {}).get(_STAMP_KEY, b"").decode(errors="replace") != stamp:
                raise _Damaged(f"{path}: stamp does not match {INDEX_FILE} (interrupted "
                               "write?)")
            return f.read(columns=columns, use_threads=False)
    except (pa.ArrowException, OSError) as exc:
        raise _Damaged(f"{path}: cannot be read as Parquet ({exc})") from exc


def _where(table: pa.Table, **equal: str) -> pa.Table:
    """The rows of ``table`` whose columns equal the values given, in file order."""
    masks = [pc.equal(table.column(col), value) for col, value in equal.items()]
    return table.filter(masks[0] if len(masks) == 1 else pc.and_(*masks))


_READ_ERRORS = (_Damaged, OSError, UnicodeDecodeError, ValueError, KeyError, TypeError,
                IndexError, AttributeError, pa.ArrowException)


def read_rows_head(episode_dir: str | Path) -> TimelineIndex | None:
    """What answers need of a saved index besides the bodies' series, read lean: the
    episode's id, times, bodies, config, stamp and the contacts fluents between two bodies (a
    body's ``data`` rows list them); ``series`` and everything else empty. None (with a
    warning naming the file) when it is missing or damaged. Freshness is the caller's to
    check (the knowledge base's facts cache did).
    """
    d = Path(episode_dir)
    try:
        info = json.loads((d / INDEX_FILE).read_text(encoding="utf-8"))
        stamp = str(info["stamp"])
        if not all(isinstance(b, str) for b in info["bodies"]):  # a store someone else wrote
            raise ValueError(f"bodies in {INDEX_FILE} are not names: {info['bodies']!r:.80}")
        bodies = [sys.intern(b) for b in info["bodies"]]
        p = d / INTERVALS_FILE
        table = _where(_read_checked(p, INTERVALS_SCHEMA, stamp), kind="fluent",
                       name="contacts")
        # Between two bodies only, picked in Arrow: the particles' contacts are most rows.
        inside = pa.array(bodies, _S)
        table = table.filter(pc.and_(pc.is_in(table.column("a1"), value_set=inside),
                                     pc.is_in(table.column("a2"), value_set=inside)))
        fluents, _ = _intervals(table, p)
        eid = str(info.get("episode_id", d.name))
        return TimelineIndex(
            id=eid, meta={"episode_id": eid}, t_begin=float(info["t_begin"]),
            t_end=float(info["t_end"]), objects={}, fluents=fluents, events={},
            bodies=tuple(bodies), series={}, tilts={},
            config=TimelineConfig(**info["config"]), tolerances=dict(info["tolerances"]),
            source=d, stamp=stamp)
    except _READ_ERRORS as exc:
        log.warning("cannot read the timeline index of %s: %s: %s", d, type(exc).__name__, exc)
        return None


def read_body_series(episode_dir: str | Path, body: str, stamp: str
                     ) -> tuple[np.ndarray, np.ndarray] | None:
    """One body's series from the saved index: ``(times (n,), values (n, 19))``, float64, the
    very arrays :func:`read_index` gives for it. Only the body, kind, time and value columns
    are decoded (no tilt angles), and only this body's rows are converted. ``stamp`` is the
    one of timeline.json that the caller's facts were written from (``read_rows_head``).
    None (with a warning naming the file) when the file is missing, damaged, of another
    stamp, or has no series or tilt rows of ``body``.
    """
    p = Path(episode_dir) / BODIES_FILE
    try:
        table = _read_checked(p, BODIES_SCHEMA, stamp, ["body", "kind", "time", *VALUE_COLUMNS])
        mine, kind = pc.equal(table.column("body"), body), table.column("kind")
        s, t = (pc.fill_null(pc.and_(mine, pc.equal(kind, k)), False).to_numpy()
                for k in ("series", "tilt"))
        if not s.any() or not t.any():
            raise _Damaged(f"{p}: body {body!r} (from {INDEX_FILE}) has no series or tilt "
                           "rows")
        V = np.stack([table.column(c).to_numpy()[s] for c in VALUE_COLUMNS], axis=1)
        return table.column("time").to_numpy()[s], np.ascontiguousarray(V, dtype=np.float64)
    except _READ_ERRORS as exc:
        log.warning("cannot read the series of %r from %s: %s: %s", body, p,
                    type(exc).__name__, exc)
        return None


def read_rows_index(episode_dir: str | Path) -> TimelineIndex | None:
    """:func:`read_rows_head` with every body's series (all of bodies.parquet read once)."""
    head = read_rows_head(episode_dir)
    if head is None:
        return None
    p = head.source / BODIES_FILE
    try:
        max_tilt = dict.fromkeys(head.bodies, 0.0)  # tilts are not kept
        series, _ = _bodies(_read_parquet(p, BODIES_SCHEMA, head.stamp), p, list(head.bodies),
                            max_tilt)
    except _READ_ERRORS as exc:
        log.warning("cannot read the timeline index of %s: %s: %s", head.source,
                    type(exc).__name__, exc)
        return None
    return dataclasses.replace(head, series=series)


def read_index(episode_dir: str | Path, config: TimelineConfig | None = None,
               tolerances: dict[str, float] | None = None, *,
               meta: dict[str, Any] | None = None,
               meta_bytes: bytes | None = None) -> TimelineIndex | None:
    """The saved index of ``episode_dir`` if it is there, whole and fresh; otherwise None.

    Fresh means made with this ``config``, these value ``tolerances``, this ``INDEX_VERSION``
    and this episode's files. Never raises on a damaged index (or episode): it logs a warning
    naming the file and returns None, and the caller rebuilds. ``meta`` / ``meta_bytes`` (the
    parsed and raw meta.json) save reading meta.json again when the caller has them.
    """
    d = Path(episode_dir)
    path = d / INDEX_FILE
    if not path.is_file():
        log.debug("%s: no timeline index yet", d)
        return None
    try:
        if meta_bytes is None:
            meta_bytes = (d / "meta.json").read_bytes()
        if meta is None:
            meta = read_meta(d)
        want = episode_stamp(d, config, tolerances, meta_bytes=meta_bytes)
    except (OSError, EpisodeError) as exc:
        log.warning("cannot check the timeline index of %s: %s", d, exc)
        return None
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(info, dict) or info.get("format") != INDEX_FORMAT:
            raise _Damaged(f"{path}: not a {INDEX_FORMAT} file")
        if info.get("stamp") != want:
            log.debug("%s: timeline index is stale (other config, tolerances, version or "
                      "episode files)", d)
            return None
        p = d / INTERVALS_FILE
        fluents, events = _intervals(_read_parquet(p, INTERVALS_SCHEMA, want), p)
        bodies = [sys.intern(str(b)) for b in info["bodies"]]
        p = d / BODIES_FILE
        series, tilts = _bodies(_read_parquet(p, BODIES_SCHEMA, want), p, bodies,
                                info["max_tilt"])
        index = TimelineIndex(
            id=str(meta.get("episode_id", "episode")),
            meta={k: v for k, v in meta.items() if k not in DROPPED_META},
            t_begin=float(meta["t_begin"]), t_end=float(meta["t_end"]),
            objects=dict(meta["objects"]), fluents=fluents, events=events,
            bodies=tuple(bodies), series=series, tilts=tilts,
            config=config or TimelineConfig(), tolerances=band(tolerances)[0], source=d,
            stamp=want)
    except _Damaged as exc:
        log.warning("damaged timeline index, rebuilding: %s", exc)
        return None
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError, IndexError,
            AttributeError, pa.ArrowException) as exc:
        log.warning("damaged timeline index, rebuilding: %s: %s: %s", path,
                    type(exc).__name__, exc)
        return None
    return index


__all__ = ["BODIES_FILE", "INDEX_FILE", "INDEX_FILES", "INTERVALS_FILE", "read_body_series",
           "read_index", "read_index_stamp", "read_rows_head", "read_rows_index", "write_index"]
