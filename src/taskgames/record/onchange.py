"""On-change selection: which samples of a stream of state vectors become rows.

A row is kept when some component moved by more than its tolerance from the value the row
before it holds (a dead band), so sample-and-hold reproduces every sample to within the
tolerance. The selection runs over whole chunks of samples: a vectorised pre-check drops the
objects that stay inside their band for the whole chunk, and only the others are scanned step
by step (vectorised over those objects).
"""

from __future__ import annotations

import numpy as np


class DeadBand:
    """Held values of ``n`` streams of ``k``-vectors and their dead band.

    Parameters
    ----------
    tol : ndarray, shape (k,)
        Tolerance of every component.
    n : int
        Number of streams (objects).
    """

    def __init__(self, tol: np.ndarray, n: int):
        self.tol = np.asarray(tol, np.float64)
        self.held = np.zeros((n, self.tol.size))
        self.started = np.zeros(n, bool)

    def select(self, X: np.ndarray) -> np.ndarray:
        """Choose the rows of a chunk.

        Parameters
        ----------
        X : ndarray, shape (T, n, k)
            The samples of the chunk, in time order.

        Returns
        -------
        keep : ndarray of bool, shape (T, n)
            True where a row is written; the held values move on to those samples.
        """
        T, n, _ = X.shape
        keep = np.zeros((T, n), bool)
        if T == 0:
            return keep
        new = ~self.started
        if new.any():
            keep[0, new] = True
            self.held[new] = X[0, new]
            self.started[new] = True
        hi = X.max(axis=0)
        lo = X.min(axis=0)
        moved = ((hi - self.held) > self.tol) | ((self.held - lo) > self.tol)
        active = np.flatnonzero(moved.any(axis=1))
        if active.size == 0:
            return keep
        whole = active.size == n
        Xa = X if whole else X[:, active]
        H = self.held if whole else self.held[active]
        D = np.empty_like(H)
        B = np.empty(H.shape, bool)
        tol = self.tol
        for t in range(T):
            np.subtract(Xa[t], H, out=D)
            np.abs(D, out=D)
            np.greater(D, tol, out=B)
            hit = np.flatnonzero(B.any(axis=1))
            if hit.size:
                H[hit] = Xa[t, hit]
                keep[t, hit if whole else active[hit]] = True
        if not whole:
            self.held[active] = H
        return keep
