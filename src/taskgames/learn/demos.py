"""Demonstrations from files: the seam between recorded data and the learners.

Column layout (CSV header, or one 1-D array per key in an ``.npz``):

``x_<name>``     state ξ (at least one; order of appearance is the state order)
``xdot_<name>``  velocity ξ̇ (optional; one per ``x_`` column, same names) — if absent, velocities
                 are differentiated per demonstration with ``np.gradient`` over ``t`` (or unit
                 steps if there is no ``t`` column)
``t``            time in seconds (optional)
``demo``         demonstration id (optional; a file without it is one demonstration)
any other name   a feature column, selected by name with ``features=[...]``
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Demo:
    """One demonstration.

    X : ndarray, shape (n, d); X_dot : ndarray, shape (n, d); features : ndarray, shape (n, f);
    names : feature names (length f); state_names : state names (length d).
    """

    X: np.ndarray
    X_dot: np.ndarray
    features: np.ndarray
    names: tuple[str, ...]
    state_names: tuple[str, ...] = ()


def _read_columns(path: Path) -> dict[str, np.ndarray]:
    if path.suffix == ".npz":
        with np.load(path, allow_pickle=False) as data:
            return {k: np.asarray(data[k]).reshape(-1) for k in data.files}
    if path.suffix == ".csv":
        with path.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
        if not rows:
            raise ValueError(f"{path} has no data rows")
        cols = {}
        for k in rows[0]:
            try:
                cols[k] = np.array([float(r[k]) for r in rows])
            except ValueError as exc:
                raise ValueError(f"{path}: column {k!r} is not numeric ({exc})") from exc
        return cols
    raise ValueError(f"{path}: unsupported demo file type {path.suffix!r}; use .csv or .npz")


def load_demos(paths: Sequence[str | Path], features: Sequence[str] = ()) -> list[Demo]:
    """Read demonstrations from .csv/.npz files (column layout in the module docstring).

    Raises ValueError naming the file and demo when a requested feature is missing in it.
    """
    demos: list[Demo] = []
    for p in map(Path, paths):
        if not p.exists():
            raise ValueError(f"demo file {p} does not exist")
        cols = _read_columns(p)
        xs = [k for k in cols if k.startswith("x_")]
        if not xs:
            raise ValueError(f"{p} has no state columns; name them x_<name> (got {list(cols)})")
        missing = [f for f in features if f not in cols]
        if missing:
            raise ValueError(
                f"{p} lacks feature column(s) {missing}; every demo must record every feature "
                f"(available: {[k for k in cols if not k.startswith(('x_', 'xdot_'))]})"
            )
        n = len(cols[xs[0]])
        ids = cols.get("demo", np.zeros(n))
        for did in dict.fromkeys(ids.tolist()):
            sel = ids == did
            X = np.column_stack([cols[k][sel] for k in xs])
            vel = ["xdot_" + k[2:] for k in xs]
            if all(v in cols for v in vel):
                X_dot = np.column_stack([cols[v][sel] for v in vel])
            else:
                if sel.sum() < 2:
                    raise ValueError(f"{p} demo {did}: one sample, cannot differentiate")
                t = cols["t"][sel] if "t" in cols else np.arange(sel.sum(), dtype=float)
                X_dot = np.gradient(X, t, axis=0)
            R = np.column_stack([cols[f][sel] for f in features]) if features else np.empty(
                (int(sel.sum()), 0))
            demos.append(Demo(X, X_dot, R, tuple(features), tuple(k[2:] for k in xs)))
    if len({d.X.shape[1] for d in demos}) > 1:
        raise ValueError("demo files have different state columns; record the same x_ columns")
    return demos
