"""Parquet files of an episode: zstd, names dictionary-encoded, fsynced, checked on read."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from taskgames.record.errors import EpisodeError

COMPRESSION = "zstd"
COMPRESSION_LEVEL = 6
_NAME_COLUMNS = ("obj", "o1", "o2")


def conform(table: pa.Table, schema: pa.Schema, what: str) -> pa.Table:
    """Return ``table`` cast to ``schema`` (same columns, same order), or raise ``ValueError``.

    Accepts plain string columns where the schema wants dictionaries and float64 where it wants
    float32; refuses missing or extra columns, nulls and NaN/inf values, naming the column.
    """
    if not isinstance(table, pa.Table):
        raise ValueError(f"{what} must be a pyarrow.Table, got {type(table).__name__}; "
                         f"build it with pa.Table.from_pydict(..., schema=...) or monitor.table()")
    missing = [n for n in schema.names if n not in table.column_names]
    extra = [n for n in table.column_names if n not in schema.names]
    if missing or extra:
        raise ValueError(f"{what} columns do not match the schema: missing {missing}, "
                         f"unexpected {extra}; see taskgames.record.schema")
    columns = []
    for field in schema:
        col = table.column(field.name)
        if col.null_count:
            raise ValueError(f"{what} column {field.name!r} has {col.null_count} null values; "
                             f"every value must be set")
        try:
            col = col.cast(field.type)
        except (pa.ArrowInvalid, pa.ArrowNotImplementedError) as exc:
            raise ValueError(f"{what} column {field.name!r} has type {col.type}, expected "
                             f"{field.type}; convert it before writing") from exc
        if pa.types.is_floating(field.type) and len(col):
            finite = pc.all(pc.is_finite(col)).as_py()
            if not finite:
                bad = int(np.count_nonzero(~np.isfinite(col.to_numpy())))
                raise ValueError(f"{what} column {field.name!r} has {bad} NaN or infinite "
                                 f"values; fix the producer (unstable simulation?) or drop rows")
        columns.append(col)
    return pa.Table.from_arrays(columns, schema=schema)


def storage_order(table: pa.Table, keys: tuple[str, ...]) -> pa.Table:
    """Rows grouped by the name columns ``keys`` (in name order), by time within a group.

    One object's rows side by side vary smoothly, which the byte-stream-split encoding and
    zstd compress far better than rows interleaved by time.
    """
    if table.num_rows == 0 or not keys:
        return table
    sort = [table.column("time").to_numpy()]
    for key in reversed(keys):
        names = table.column(key).cast(pa.string()).combine_chunks()
        enc = pc.dictionary_encode(names)
        dictionary = np.asarray(enc.dictionary.to_pylist(), dtype=object)
        rank = np.argsort(np.argsort(dictionary, kind="stable"), kind="stable")
        sort.append(rank[enc.indices.to_numpy()])
    return table.take(pa.array(np.lexsort(sort)))


def write_table(table: pa.Table, path: Path) -> int:
    """Write ``table`` to ``path`` and fsync it; return the file size in bytes."""
    dict_cols = [n for n in _NAME_COLUMNS if n in table.column_names]
    with open(path, "wb") as fh:
        pq.write_table(
            table,
            fh,
            compression=COMPRESSION,
            compression_level=COMPRESSION_LEVEL,
            use_dictionary=dict_cols or False,
            # Float columns of on-change logs compress far better split into byte planes.
            use_byte_stream_split=[n for n in table.column_names
                                   if pa.types.is_floating(table.schema.field(n).type)],
        )
        fh.flush()
        os.fsync(fh.fileno())
    return path.stat().st_size


def read_table(path: Path, schema: pa.Schema) -> pa.Table:
    """Read a Parquet file written by :func:`write_table` and check it against ``schema``."""
    if path.exists() and not path.is_file():
        raise EpisodeError(path, "is not a file (a directory?); the episode is damaged — delete "
                                 "it (`taskgames episodes delete ID`) and record it again")
    if not path.is_file():
        raise EpisodeError(path, "the file is missing; the episode is incomplete — delete it "
                                 "(`taskgames episodes delete ID`) or restore the file")
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as exc:
        raise EpisodeError(path, f"cannot be read as Parquet ({exc}); the file is corrupt or "
                                 "truncated — delete the episode and record it again") from exc
    if not table.schema.equals(schema, check_metadata=False):
        try:
            table = conform(table.select([n for n in schema.names
                                          if n in table.column_names]), schema, path.name)
        except (ValueError, KeyError) as exc:
            raise EpisodeError(path, f"does not match the episode schema ({exc}); it was written "
                                     "by another program or version") from exc
    return table


def empty_table(schema: pa.Schema) -> pa.Table:
    """A table with no rows in ``schema`` (e.g. the contacts of an episode without contacts)."""
    return schema.empty_table()
