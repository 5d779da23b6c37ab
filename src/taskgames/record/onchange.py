"""On-change selection: which samples of a stream of state vectors become rows.

A sample becomes a row when some component moved by more than its tolerance from the value in
the stream's last row (a dead band around the held value), and the first sample of every stream
always does. Sample-and-hold therefore reproduces every sample to within the tolerances, and a
value that jitters by less than its tolerance writes no rows at all.
"""

from __future__ import annotations

import numpy as np

from taskgames.record.kernels import dead_band


class DeadBand:
    """Held values of ``n`` streams of ``k``-vectors and their dead band.

    Parameters
    ----------
    tol : ndarray, shape (k,)
        Tolerance of every component (>= 0).
    n : int
        Number of streams (objects).
    dtype : numpy dtype
        Dtype of the samples.
    """

    def __init__(self, tol: np.ndarray, n: int, dtype=np.float32):
        self.tol = np.asarray(tol, np.float64)
        self.held = np.zeros((n, self.tol.size), dtype)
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
        keep = np.zeros(X.shape[:2], bool)
        if X.shape[0]:
            dead_band(np.ascontiguousarray(X, self.held.dtype), self.tol, self.held,
                      self.started, keep)
        return keep
