"""SEDS (Khansari-Zadeh & Billard 2011): a GMM dynamical system that is globally asymptotically
stable at its target by construction.

The fitted mixture is exported as an ordinary joint GMM over (ξ, [ρ,] ξ̇) in world coordinates
whose regression matrices are exactly ``[A_k 0]`` and whose offsets make E[ξ̇ | ξ, k] =
A_k (ξ − ξ*), so GMR (eq. 7) evaluates ``f(ξ) = Σ_k h_k(ξ) A_k (ξ − ξ*)``. With
``A_k + A_kᵀ ≼ −2εI`` for every k, ``V(ξ) = ‖ξ − ξ*‖²`` has ``dV/dt < 0`` away from ξ*.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence

import numpy as np
from scipy.optimize import minimize

from taskgames.learn.base import DynamicalSystem
from taskgames.learn.gmm import fit_gmm
from taskgames.learn.seds_core import DIAG_FLOOR, Layout, objective, responsibilities
from taskgames.learn.threads import one_blas_thread
from taskgames.learn.validation import as_1d, check_features_vary, check_n_samples

log = logging.getLogger(__name__)

OBJECTIVES = ("mse", "likelihood")
INITS = ("em", "time")
METRICS = ("euclidean", "learned")
INIT_RIDGE = 1e-3
"""Ridge of the initial least squares for A_k, relative to each component's mean scatter."""


def _stable_projection(A: np.ndarray, margin: float, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Nearest (B, U) with −(BBᵀ + εI) + (U − Uᵀ) having symmetric part ≼ −margin·I."""
    sym = 0.5 * (A + np.swapaxes(A, 1, 2))
    lam, Q = np.linalg.eigh(sym)
    lam = np.minimum(lam, -margin)
    B = Q * np.sqrt(np.maximum(-lam - eps, 0.0))[:, None, :]
    U = np.triu(0.5 * (A - np.swapaxes(A, 1, 2)), 1)
    return B, U


def _check_weights(sample_weight, n: int) -> np.ndarray:
    """Sample weights as (n,) with mean 1; a clear error for a wrong length or bad values."""
    try:
        parts = sample_weight if isinstance(sample_weight, (list, tuple)) else [sample_weight]
        w = np.concatenate([np.asarray(p, dtype=float).reshape(-1) for p in parts])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"sample_weight must be numbers, one per sample: {exc}") from exc
    if w.shape[0] != n:
        raise ValueError(f"sample_weight has {w.shape[0]} value(s) for {n} samples; give one "
                         "weight per sample")
    if not np.all(np.isfinite(w)) or w.min() < 0 or w.sum() <= 0:
        raise ValueError("sample_weight must be finite, >= 0 and not all 0; got min "
                         f"{np.min(w):.3g}, sum {np.sum(w):.3g}: drop or fix those weights")
    return w * (n / w.sum())


class StableMixture(DynamicalSystem):
    """Fitting shared by SEDS (gating on ξ) and StableExtGMM (gating on ξ and ρ)."""

    _fitted = DynamicalSystem._fitted + ("target_", "A_", "P_", "n_iter_", "train_time_")

    def __init__(self, n_components: int = 6, objective: str = "mse", random_state: int | None = 0,
                 max_iter: int = 300, lik_weight: float = 0.02, eps: float = 1e-3,
                 reg_covar: float = 1e-6, tol: float = 1e-9, init: str = "em",
                 lyapunov_metric: str = "euclidean", slow_weight: float = 1.0) -> None:
        self.lyapunov_metric = lyapunov_metric
        self.slow_weight = slow_weight
        self.n_components = n_components
        self.init = init
        self.objective = objective
        self.random_state = random_state
        self.max_iter = max_iter
        self.lik_weight = lik_weight
        self.eps = eps
        self.reg_covar = reg_covar
        self.tol = tol

    def fit(self, X, X_dot, features=None, target=None,
            feature_names: Sequence[str] | None = None, sample_weight=None):
        """Fit to demonstrations.

        Parameters
        ----------
        X, X_dot : ndarray, shape (n_samples, n_dims), or lists of per-demo arrays
        features : ndarray, shape (n_samples, n_features), or list (StableExtGMM only)
        target : ndarray, shape (n_dims,), optional
            The attractor ξ*. Default: the mean of the demonstrations' last samples (a single
            array counts as one demonstration, so pass lists of demos or ``target=``).
        sample_weight : ndarray, shape (n_samples,), or list of per-demo arrays, optional
            Non-negative weight of each sample's velocity error in the "mse" objective (scaled to
            mean 1; the likelihood terms stay unweighted). Default: all 1.
        """
        t0 = time.perf_counter()
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}, got {self.objective!r}")
        if self.init not in INITS:
            raise ValueError(f"init must be one of {INITS}, got {self.init!r}")
        if self.lyapunov_metric not in METRICS:
            raise ValueError(f"lyapunov_metric must be one of {METRICS}, got "
                             f"{self.lyapunov_metric!r}")
        if not (np.isfinite(self.slow_weight) and self.slow_weight > 0):
            raise ValueError(f"slow_weight must be a finite number > 0 (1: plain MSE), got "
                             f"{self.slow_weight!r}")
        X, X_dot, R, lengths = self._prepare(X, X_dot, features, feature_names)
        K, d = self.n_components, X.shape[1]
        check_n_samples(X.shape[0], K)
        weights = None if sample_weight is None else _check_weights(sample_weight, X.shape[0])
        if target is None:
            ends = np.cumsum(lengths) - 1
            target = X[ends].mean(axis=0)
        self.target_ = as_1d(target, "target", d)
        Xs = X - self.target_
        # Scalar scales keep A's eigenvalue signs; ρ may be standardised freely (gating only).
        sx = float(np.sqrt((Xs**2).sum(axis=1).mean())) or 1.0
        sv = float(np.sqrt((X_dot**2).sum(axis=1).mean())) or 1.0
        if R is not None:
            check_features_vary(R, feature_names)
            r_mean, r_std = R.mean(axis=0), R.std(axis=0)
            Z = np.hstack([Xs / sx, (R - r_mean) / r_std])
        else:
            r_mean, r_std = np.zeros(0), np.ones(0)
            Z = Xs / sx
        V = X_dot / sv
        p = Z.shape[1]
        lay = Layout(K, d, p, self.objective == "likelihood",
                     quadratic=self.lyapunov_metric == "learned")
        # The matrices are tiny: BLAS threads only add synchronisation (6x slower on 2 cores).
        with one_blas_thread():
            theta0 = self._init(Z, V, lay, lengths)
            res = minimize(
                objective, theta0, jac=True, method="L-BFGS-B",
                args=(lay, Z, V, self.eps, self.lik_weight, weights, self.slow_weight),
                options={"maxiter": self.max_iter, "ftol": self.tol, "gtol": 1e-7},
            )
        self.n_iter_ = int(res.nit)
        P = lay.unpack(res.x, self.eps)
        self._export(P, Z, V, sx, sv, r_mean, r_std, lay)
        self.train_time_ = time.perf_counter() - t0
        self._build()
        log.debug("%s: %d iterations, J=%.4g, %.3f s", type(self).__name__, res.nit, res.fun,
                  self.train_time_)
        return self

    def _init(self, Z: np.ndarray, V: np.ndarray, lay: Layout, lengths) -> np.ndarray:
        """Start from a GMM of the joint (z, v), then least-squares stable A_k.

        ``init="em"``: EM with k-means++; ``init="time"``: each demo cut into K equal time
        segments, component k = the k-th segments of all demos (as the original SEDS code).
        """
        K, d = lay.K, lay.d
        p = Z.shape[1]
        if self.init == "time":
            seg = np.concatenate([np.minimum((np.arange(n) * K) // n, K - 1) for n in lengths])
            Y = np.hstack([Z, V])
            if np.bincount(seg, minlength=K).min() < 2:
                raise ValueError(f"init='time' needs >= 2 samples per segment; demos of lengths "
                                 f"{lengths} are too short for n_components={K}: use init='em'")
            pri = np.array([(seg == k).mean() for k in range(K)])
            mu = np.array([Y[seg == k].mean(0) for k in range(K)])
            cov = np.array([np.cov(Y[seg == k].T) for k in range(K)])
        else:
            pri, mu, cov = fit_gmm(np.hstack([Z, V]), K, reg_covar=max(self.reg_covar, 1e-4),
                                   random_state=self.random_state, max_iter=100)
        Sz = cov[:, :p, :p] + 1e-4 * np.eye(p)
        L = np.linalg.cholesky(Sz)
        L[:, np.arange(p), np.arange(p)] = np.maximum(np.diagonal(L, axis1=1, axis2=2),
                                                      2 * DIAG_FLOOR)
        # Responsibilities on the gating marginal, then weighted least squares v ≈ A_k x.
        h = responsibilities(Z, pri, mu[:, :p], L)
        X = Z[:, :d]
        XX = np.einsum("nk,na,nb->kab", h, X, X)
        VX = np.einsum("nk,na,nb->kab", h, V, X)
        # Ridge relative to each component's own scatter: where a component's samples are
        # nearly collinear (e.g. the rim held at the lips while only the tilt changes) the plain
        # least squares has near-null directions and returns A entries of hundreds, which
        # L-BFGS then cannot recover from (one component's prior collapses to 0).
        ridge = INIT_RIDGE * np.trace(XX, axis1=1, axis2=2) / d + 1e-6
        A = VX @ np.linalg.inv(XX + ridge[:, None, None] * np.eye(d))
        B, U = _stable_projection(A, margin=self.eps + 0.05, eps=self.eps)
        M = None
        if lay.likelihood:
            res = V[:, None, :] - np.einsum("kab,nb->nka", A, X)
            S = np.einsum("nk,nka,nkb->kab", h, res, res) / h.sum(0)[:, None, None]
            M = np.linalg.cholesky(S + 1e-4 * np.eye(d))
        return lay.pack(np.log(pri), mu[:, :p], L, B, U, M)

    def _export(self, P, Z, V, sx, sv, r_mean, r_std, lay: Layout) -> None:
        """Write the optimum as a world-frame joint GMM over (ξ, [ρ,] ξ̇)."""
        K, d, p = lay.K, lay.d, lay.p
        a = P["a"]
        pri = np.exp(a - a.max())
        self.priors_ = pri / pri.sum()
        scale = np.concatenate([np.full(d, sx), r_std])
        shift = np.concatenate([self.target_, r_mean])
        mu_z = P["mu"] * scale + shift
        Sz = (P["L"] @ np.swapaxes(P["L"], 1, 2)) * np.outer(scale, scale)[None]
        A = P["A"] * (sv / sx)
        E = np.concatenate([A, np.zeros((K, d, p - d))], axis=2)  # ξ̇ = [A 0] (z − z*)
        if lay.likelihood:
            S = (P["M"] @ np.swapaxes(P["M"], 1, 2)) * sv**2
        else:
            # Velocity noise per component: responsibility-weighted residual covariance.
            h = responsibilities(Z, self.priors_, P["mu"], P["L"])
            res = (V[:, None, :] - np.einsum("kab,nb->nka", P["A"], Z[:, :d])) * sv
            S = np.einsum("nk,nka,nkb->kab", h, res, res) / np.maximum(h.sum(0), 1e-12)[:, None,
                                                                                           None]
            S = S + 1e-6 * sv**2 * np.eye(d)
        mu_v = np.einsum("kab,kb->ka", A, mu_z[:, :d] - self.target_)
        Svz = E @ Sz
        Svv = Svz @ np.swapaxes(E, 1, 2) + S
        D = p + d
        cov = np.empty((K, D, D))
        cov[:, :p, :p] = Sz
        cov[:, p:, :p] = Svz
        cov[:, :p, p:] = np.swapaxes(Svz, 1, 2)
        cov[:, p:, p:] = Svv
        self.means_ = np.hstack([mu_z, mu_v])
        self.covariances_ = cov
        self.A_ = A
        # V(ξ) = (ξ − ξ*)ᵀ P (ξ − ξ*) in world units (P = I for the Euclidean metric).
        self.P_ = (P["P"] / sx**2) if lay.quadratic else np.eye(d)

    def _metric(self) -> np.ndarray:
        # Files written before the learned metric existed have no P_: the metric was I.
        P = getattr(self, "P_", None)
        return np.eye(int(self.n_dims_)) if P is None else P

    def max_eigenvalue(self) -> float:
        """Largest eigenvalue of P A_k + A_kᵀ P over all components (< 0 ⇒ provably stable).

        P is the Lyapunov metric ``P_`` (the identity for ``lyapunov_metric="euclidean"``, where
        this is the eigenvalue of A_k + A_kᵀ), scaled to unit largest eigenvalue so the figure
        does not depend on P's arbitrary scale.
        """
        self._check_fitted()
        P = self._metric()
        P = P / np.linalg.eigvalsh(P).max()
        PA = P[None] @ self.A_
        return float(np.linalg.eigvalsh(PA + np.swapaxes(PA, 1, 2)).max())

    def lyapunov(self, X) -> np.ndarray:
        """V(ξ) = (ξ − ξ*)ᵀ P (ξ − ξ*) for rows of X, shape (n,) (P = I: ‖ξ − ξ*‖²)."""
        D = np.atleast_2d(X) - self.target_
        return ((D @ self._metric()) * D).sum(axis=1)


class SEDS(StableMixture):
    """Stable Estimator of Dynamical Systems, ξ̇ = Σ_k h_k(ξ) A_k (ξ − ξ*).

    Parameters
    ----------
    n_components : int
    objective : {"mse", "likelihood"}
        Velocity MSE (plus ``lik_weight`` × the negative log-likelihood of ξ), or the joint
        negative log-likelihood, as in the original SEDS.
    random_state : int or None
        Seed of the EM initialisation.
    max_iter : int
        L-BFGS-B iterations.
    lik_weight : float
        Weight of the light likelihood term of the "mse" objective.
    eps : float
        Stability margin in scaled units: A_k + A_kᵀ ≼ −2ε·(v_scale/x_scale)·I.
    reg_covar, tol : float
        EM regulariser of the initialisation; L-BFGS-B ``ftol``.
    init : {"em", "time"}
        Initial mixture: EM (k-means++) on the joint data, or equal time segments of each demo.
    lyapunov_metric : {"euclidean", "learned"}
        The Lyapunov function V = (ξ − ξ*)ᵀ P (ξ − ξ*) that the construction guarantees to
        decrease: P = I (the original SEDS: ‖ξ − ξ*‖ shrinks at every instant) or a learned
        P ≻ 0 shared by all components (A_k = P⁻¹ N_k, P A_k + A_kᵀ P ≼ −2εP), which lets the
        motion move away from the target for a while; fitted as ``P_``.
    slow_weight : float
        κ of the "mse" objective: the error along each demonstrated velocity counts κ times
        where the model is slower than the demonstration (1: plain MSE). Demos of one task
        differ in duration; κ > 1 fits the faster ones more closely, so that reproductions
        arrive by the demos' horizon (docs/learning.md, LASA).
    """

    uses_features = False
