"""On-change selection: which samples of a stream of state vectors become rows.

Every component ``x`` with tolerance ``tol > 0`` is seen through a fixed grid of cells of width
``tol`` (cell index ``rint(x / tol)``); a sample becomes a row when some component is in another
cell than at the sample before (components with ``tol == 0``: when they changed at all). Between
two rows every component stays in the cell of the first, so sample-and-hold reproduces every
sample to within its tolerance, and a value that drifts writes one row per ``tol`` it travels.
Unlike a dead band centred on the last row, a value dithering across a cell boundary by less
than ``tol`` also writes rows; in exchange the selection is a few whole-chunk array operations
with no loop over time steps, which keeps the monitors' cost small.
"""

from __future__ import annotations

import numpy as np


class CellGrid:
    """Quantises ``k``-vectors to tolerance cells.

    Parameters
    ----------
    tol : ndarray, shape (k,)
        Tolerance of every component (>= 0).
    """

    def __init__(self, tol: np.ndarray):
        self.tol = np.asarray(tol, np.float64)
        self._exact = self.tol == 0
        self._scale = np.where(self._exact, 1.0, 1.0 / np.where(self._exact, 1.0, self.tol))

    def cells(self, X: np.ndarray) -> np.ndarray:
        """Cell indices of ``X`` (..., k), as floats (exact values where ``tol == 0``)."""
        Q = X * self._scale
        if self._exact.any():
            Q[..., ~self._exact] = np.rint(Q[..., ~self._exact])
        else:
            np.rint(Q, out=Q)
        return Q


class OnChange:
    """Row selection for ``n`` streams sampled together (the objects of a world monitor).

    Parameters
    ----------
    tol : ndarray, shape (k,)
        Tolerance of every component.
    n : int
        Number of streams.
    """

    def __init__(self, tol: np.ndarray, n: int):
        self.grid = CellGrid(tol)
        self.tol = self.grid.tol
        self._last = np.full((n, self.tol.size), np.nan)  # cells at the previous sample

    def select(self, X: np.ndarray) -> np.ndarray:
        """Choose the rows of a chunk.

        Parameters
        ----------
        X : ndarray, shape (T, n, k)
            The samples of the chunk, in time order.

        Returns
        -------
        keep : ndarray of bool, shape (T, n)
            True where a row is written (always at a stream's first sample).
        """
        T = X.shape[0]
        keep = np.empty(X.shape[:2], bool)
        if T == 0:
            return keep
        Q = self.grid.cells(X)
        # NaN cells (no sample yet) compare unequal, so first samples are kept.
        keep[0] = (Q[0] != self._last).any(axis=1)
        if T > 1:
            np.not_equal(Q[1:], Q[:-1]).any(axis=2, out=keep[1:])
        self._last = Q[-1]
        return keep
