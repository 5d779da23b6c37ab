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


def quanta(tol: np.ndarray) -> np.ndarray:
    """Storage quanta: the power of two at most ``tol / 16`` (0 where ``tol`` is 0).

    Written values are rounded to multiples of their quantum, which float32 holds exactly, so
    the low mantissa bits are zero and the Parquet files compress several times better; the
    dead band is narrowed by half a quantum so that the stored value is still within ``tol``.
    """
    tol = np.asarray(tol, np.float64)
    with np.errstate(divide="ignore"):
        q = np.where(tol > 0, 2.0 ** np.floor(np.log2(np.where(tol > 0, tol, 1.0) / 16)), 0.0)
    return q


def quantise(values: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``values`` (..., k) rounded to multiples of ``q`` (k,) where ``q > 0``, as float32.

    Scaling by a power of two is exact in float32, so the rounding is done in float32.
    """
    out = np.asarray(values, np.float32)
    exact = q <= 0
    scale = np.where(exact, 1.0, q).astype(np.float32)
    r = np.round(out / scale) * scale
    if exact.any():
        r[..., exact] = out[..., exact]
    return r
