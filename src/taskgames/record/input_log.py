"""The input log: the hand's target pose and grip as the input source gave them, on change."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import pyarrow as pa

from taskgames.record.schema import INPUT_SCHEMA
from taskgames.record.tolerances import resolve_tolerances

_KEYS = ("target_pos", "target_quat", "grip")


class InputLog:
    """Rows ⟨time, target_pos, target_quat, grip⟩ whenever the input changed.

    A row is kept when a component moved by more than its tolerance from the last row (defaults
    1e-4 m, 1e-3, 1e-3); the last input given is always kept, so replaying the rows with
    sample-and-hold feeds the controller every input to within the tolerances.

    Parameters
    ----------
    tolerances : dict, optional
        Overrides for ``target_pos``, ``target_quat``, ``grip``.
    """

    def __init__(self, *, tolerances: Mapping[str, float] | None = None):
        self.tolerances = resolve_tolerances(tolerances, _KEYS)
        self._tol = [self.tolerances["target_pos"]] * 3 + [self.tolerances["target_quat"]] * 4 \
            + [self.tolerances["grip"]]
        self._rows: list[tuple[float, ...]] = []
        self._last: tuple[float, ...] | None = None

    def append(self, time: float, target_pos: Sequence[float], target_quat: Sequence[float],
               grip: float) -> bool:
        """Log the input at ``time`` (s); returns whether a row was written for it."""
        row = (float(time), *map(float, target_pos), *map(float, target_quat), float(grip))
        if len(row) != 9:
            raise ValueError(f"target_pos needs 3 and target_quat 4 (w, x, y, z) values, got "
                             f"{len(target_pos)} and {len(target_quat)}")
        # One sum tells that every value is finite (an overflow to inf is checked value by
        # value before it is called an error).
        if not math.isfinite(sum(row)) and not all(math.isfinite(v) for v in row):
            raise ValueError(f"input at time {time!r} has a NaN or infinite value: {row[1:]}; "
                             "check the input source")
        rows = self._rows
        if not rows:
            keep = True
        else:
            last = rows[-1]
            if row[0] < last[0]:
                raise ValueError(f"input times must not go back: {row[0]} after {last[0]}")
            # A plain loop: this runs at every decision of a player (100 Hz), where building
            # generators and zips costs more than the comparisons.
            keep = False
            tol = self._tol
            for j in range(8):
                if abs(row[j + 1] - last[j + 1]) > tol[j]:
                    keep = True
                    break
        if keep:
            if rows and rows[-1][0] == row[0]:
                rows[-1] = row  # a new value at the same time replaces the old one
            else:
                rows.append(row)
        self._last = row
        return keep

    def __len__(self) -> int:
        return len(self._rows)

    def table(self) -> pa.Table:
        """The rows as an ``INPUT_SCHEMA`` table, with the last input as the last row."""
        rows = list(self._rows)
        if self._last is not None and rows[-1] is not self._last:
            rows.append(self._last)
        if not rows:
            return INPUT_SCHEMA.empty_table()
        a = np.array(rows)
        cols = [pa.array(a[:, j]) for j in range(9)]
        return pa.Table.from_arrays(cols, schema=INPUT_SCHEMA)
