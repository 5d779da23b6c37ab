"""Gaussian mixture regression: condition a mixture on any subset of its dimensions.

Everything that does not depend on the query point is computed once in the constructor, so a
single query (:meth:`GMR.predict_one`) costs one matrix-vector product for all K components, a
log-sum-exp and one vector-matrix product — it runs inside a 1 kHz control loop.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from taskgames.learn.threads import one_blas_thread


class GMR:
    """Conditional of a Gaussian mixture P(y | x) for input dims ``in_idx``, output ``out_idx``.

    Parameters
    ----------
    priors : ndarray, shape (K,)
    means : ndarray, shape (K, D)
    covariances : ndarray, shape (K, D, D)
    in_idx, out_idx : sequence of int
        Dimensions conditioned on (x) and predicted (y).

    Notes
    -----
    Per component k, with Σ_xx = L Lᵀ (Cholesky) and P = L⁻¹:
    ``log w_k(x) = log π_k − ½ log|2πΣ_xx| − ½‖P x − P μ_x‖²`` and
    ``E[y | x, k] = W_k x + b_k`` with ``W_k = Σ_yx Σ_xx⁻¹`` and ``b_k = μ_y − W_k μ_x``.
    ``P/√2`` and ``W`` of all components are stacked into one matrix ``M`` of shape
    (K·(n_in + n_out), n_in), so both quantities for all components are ``M @ x − c``.
    """

    def __init__(
        self,
        priors: np.ndarray,
        means: np.ndarray,
        covariances: np.ndarray,
        in_idx: Sequence[int],
        out_idx: Sequence[int],
    ) -> None:
        priors = np.asarray(priors, dtype=np.float64)
        means = np.asarray(means, dtype=np.float64)
        covs = np.asarray(covariances, dtype=np.float64)
        self.in_idx = np.asarray(in_idx, dtype=np.intp)
        self.out_idx = np.asarray(out_idx, dtype=np.intp)
        K, D = means.shape
        if covs.shape != (K, D, D) or priors.shape != (K,):
            raise ValueError(
                f"inconsistent mixture shapes: priors {priors.shape}, means {means.shape}, "
                f"covariances {covs.shape}; expected (K,), (K, D), (K, D, D)"
            )
        for name, idx in (("in_idx", self.in_idx), ("out_idx", self.out_idx)):
            if idx.size == 0 or idx.min() < 0 or idx.max() >= D:
                raise ValueError(f"{name} must index dimensions 0..{D - 1}, got {idx.tolist()}")
        if np.intersect1d(self.in_idx, self.out_idx).size:
            raise ValueError("in_idx and out_idx overlap; a dimension is either given or predicted")
        i, o = self.in_idx, self.out_idx
        S_xx = covs[:, i][:, :, i]
        S_yx = covs[:, o][:, :, i]
        S_yy = covs[:, o][:, :, o]
        try:
            L = np.linalg.cholesky(S_xx)
        except np.linalg.LinAlgError as exc:
            raise ValueError(
                "an input covariance block is not positive definite (singular covariance); "
                "refit with a larger reg_covar"
            ) from exc
        eye = np.eye(len(i))
        P = np.linalg.solve(L, np.broadcast_to(eye, S_xx.shape))  # L⁻¹, (K, ni, ni)
        prec = np.swapaxes(P, 1, 2) @ P
        W = S_yx @ prec  # (K, no, ni)
        mu_x, mu_y = means[:, i], means[:, o]
        b = mu_y - np.einsum("kij,kj->ki", W, mu_x)
        logdet = 2.0 * np.log(np.diagonal(L, axis1=1, axis2=2)).sum(axis=1)
        self.n_components, self.n_in, self.n_out = K, len(i), len(o)
        self.weights_ = W
        self.offsets_ = b
        self.cond_covariances_ = S_yy - W @ np.swapaxes(S_yx, 1, 2)
        self.log_norm_ = np.log(np.maximum(priors, 1e-300)) - 0.5 * (
            len(i) * np.log(2 * np.pi) + logdet
        )
        # P is stored divided by √2 so that log w_k = log_norm_k − ‖P' x − c'‖² (one op fewer).
        P = P * np.sqrt(0.5)
        stacked = np.concatenate([P.reshape(-1, len(i)), W.reshape(-1, len(i))])
        self.M_ = np.ascontiguousarray(stacked)
        self.c_ = np.concatenate([np.einsum("kij,kj->ki", P, mu_x).reshape(-1), -b.reshape(-1)])
        self._split = K * len(i)
        # Block-indicator matrices turn the per-component sums of the batch path into GEMMs.
        self._sum_in = np.kron(np.eye(K), np.ones((len(i), 1)))  # (K·ni, K)
        self._rep_out = np.kron(np.eye(K), np.ones((1, len(o))))  # (K, K·no)
        self._sum_out = np.kron(np.ones((K, 1)), np.eye(len(o)))  # (K·no, no)
        # Fast path: each component's output block gets an extra constant row (value 1), so
        # one vector-matrix product yields both Σ w_k m_k and Σ w_k.
        no, ni = len(o), len(i)
        W1 = np.concatenate([W, np.zeros((K, 1, ni))], axis=1).reshape(-1, ni)
        b1 = np.concatenate([b, np.ones((K, 1))], axis=1).reshape(-1)
        self._M1 = np.ascontiguousarray(np.concatenate([P.reshape(-1, ni), W1]))
        self._c1 = np.concatenate([self.c_[: self._split], -b1])
        self._shape1 = (K, no + 1)

    # -- batch path ------------------------------------------------------------------------------
    def _weights(self, U: np.ndarray) -> np.ndarray:
        z = U[:, : self._split]
        logw = self.log_norm_ - (z * z) @ self._sum_in
        logw -= logw.max(axis=1, keepdims=True)
        w = np.exp(logw)
        return w / w.sum(axis=1, keepdims=True)

    def responsibilities(self, X: np.ndarray) -> np.ndarray:
        """h_k(x) for every row of X, shape (n, K)."""
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        return self._weights(X @ self.M_[: self._split].T - self.c_[: self._split])

    def predict(self, X: np.ndarray, return_cov: bool = False):
        """Conditional means (eq. 4/9) of shape (n, n_out); with ``return_cov`` also eq. 5/10."""
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        with one_blas_thread():
            U = X @ self.M_.T - self.c_
            w = self._weights(U)
            mean = ((w @ self._rep_out) * U[:, self._split :]) @ self._sum_out
        if not return_cov:
            return mean
        cov = np.einsum("nk,kop->nop", w * w, self.cond_covariances_)
        return mean, cov

    # -- single-point fast path ------------------------------------------------------------------
    def predict_one(self, x: np.ndarray) -> np.ndarray:
        """Conditional mean for one input vector x, shape (n_in,) → (n_out,)."""
        u = self._M1 @ x - self._c1
        s = self._split
        z = u[:s]
        logw = self.log_norm_ - (z * z) @ self._sum_in
        r = np.exp(logw - logw.max()) @ u[s:].reshape(self._shape1)
        return r[:-1] / r[-1]
