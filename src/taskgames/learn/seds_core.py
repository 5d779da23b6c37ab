"""SEDS objective and its exact gradient, in a parameterisation that is always feasible.

Model (frame shifted so the target is the origin, inputs scaled to unit size)::

    f(x, ρ) = Σ_k h_k(z) A_k x,     z = (x, ρ),     h_k ∝ π_k N(z; μ_k, Σ_k)

Parameters, per component k:

* ``a_k``  prior logit, π = softmax(a)
* ``μ_k``  gating mean (p = d + f values)
* ``L_k``  lower-triangular Cholesky factor of Σ_k with diagonal ``exp(θ) + δ`` → Σ_k ≻ 0
* ``B_k``  (d×d) and strictly-upper ``U_k``: ``A_k = −(B_k B_kᵀ + εI) + (U_k − U_kᵀ)``, so
  ``A_k + A_kᵀ = −2(B_k B_kᵀ + εI) ≼ −2εI`` — negative definite for every parameter value
* ``M_k``  (likelihood objective only) Cholesky factor of the velocity residual covariance

Objectives (both of the original SEDS):

* ``"mse"``: ``(1/n) Σ_i ‖f(z_i) − v_i‖² − λ (1/n) Σ_i log p(z_i)``; the light likelihood term
  (λ = ``lik_weight``) keeps the gating Gaussians on the data.
* ``"likelihood"``: ``−(1/n) Σ_i log Σ_k π_k N(z_i; μ_k, Σ_k) N(v_i; A_k x_i, M_k M_kᵀ)``.

The gradient is analytic and vectorised over samples and components (no autodiff dependency,
and one objective+gradient evaluation costs a handful of BLAS calls).
"""

from __future__ import annotations

import numpy as np

DIAG_FLOOR = 1e-3  # δ: smallest Cholesky diagonal, in scaled (unit-variance) units
LOG2PI = np.log(2.0 * np.pi)


class Layout:
    """Packing of the parameter vector for K components, d dynamic dims, p gating dims."""

    def __init__(self, K: int, d: int, p: int, likelihood: bool, quadratic: bool = False) -> None:
        self.K, self.d, self.p, self.likelihood = K, d, p, likelihood
        self.quadratic = quadratic
        self.tri_p = np.tril_indices(p)
        self.tri_d = np.tril_indices(d)
        self.up_d = np.triu_indices(d, 1)
        self.diag_p = np.flatnonzero(self.tri_p[0] == self.tri_p[1])
        self.diag_d = np.flatnonzero(self.tri_d[0] == self.tri_d[1])
        sizes = [("a", K), ("mu", K * p), ("L", K * len(self.tri_p[0])), ("B", K * d * d),
                 ("U", K * len(self.up_d[0]))]
        if likelihood:
            sizes.append(("M", K * len(self.tri_d[0])))
        if quadratic:
            sizes.append(("R", len(self.tri_d[0])))
        self.slices, start = {}, 0
        for name, n in sizes:
            self.slices[name] = slice(start, start + n)
            start += n
        self.size = start

    def _tri(self, raw: np.ndarray, n: int, tri, diag_idx, K: int | None = None) -> np.ndarray:
        K = self.K if K is None else K
        raw = raw.reshape(K, -1).copy()
        raw[:, diag_idx] = np.exp(raw[:, diag_idx]) + DIAG_FLOOR
        out = np.zeros((K, n, n))
        out[:, tri[0], tri[1]] = raw
        return out

    def unpack(self, theta: np.ndarray, eps: float) -> dict:
        """The model's parameters from the flat vector ``theta``, shape (size,).

        Parameters
        ----------
        theta : ndarray, shape (size,)
            The optimiser's vector, sliced as :attr:`slices`.
        eps : float
            Stability margin: ``A_k + A_kᵀ ≼ −2ε I`` for every ``A_k`` (with the quadratic
            metric ``P A_k + A_kᵀ P ≼ −2ε P``).

        Returns
        -------
        dict
            ``a`` (K,) prior logits (their softmax are the priors), ``mu`` (K, p) gating means,
            ``L`` (K, p, p) lower-triangular gating factors (positive diagonal), ``B`` and ``A``
            (K, d, d); with the quadratic metric also ``R``, ``P`` = R Rᵀ, ``Q`` = P⁻¹ and ``N``
            (K, d, d); with the likelihood term ``M`` (K, d, d).
        """
        s, K, d, p = self.slices, self.K, self.d, self.p
        a = theta[s["a"]]
        out = {"a": a, "mu": theta[s["mu"]].reshape(K, p)}
        out["L"] = self._tri(theta[s["L"]], p, self.tri_p, self.diag_p)
        B = theta[s["B"]].reshape(K, d, d)
        U = np.zeros((K, d, d))
        U[:, self.up_d[0], self.up_d[1]] = theta[s["U"]].reshape(K, -1)
        out["B"] = B
        skew = U - np.swapaxes(U, 1, 2)
        if self.quadratic:
            # A_k = P⁻¹ N_k with P = R Rᵀ ≻ 0 shared and N_k = −(B_k B_kᵀ + εP) + skew:
            # P A_k + A_kᵀ P = N_k + N_kᵀ ≼ −2εP, so dV/dt ≤ −2εV for V = xᵀPx. The margin is
            # relative to P: with εI instead, growing P would make any margin vanish.
            R = self._tri(theta[s["R"]], d, self.tri_d, self.diag_d, K=1)[0]
            out["R"], out["P"] = R, R @ R.T
            out["Q"] = np.linalg.inv(out["P"])
            N = -(B @ np.swapaxes(B, 1, 2) + eps * out["P"]) + skew
            out["N"] = N
            out["A"] = out["Q"][None] @ N
        else:
            out["A"] = -(B @ np.swapaxes(B, 1, 2) + eps * np.eye(d)) + skew
        if self.likelihood:
            out["M"] = self._tri(theta[s["M"]], d, self.tri_d, self.diag_d)
        return out

    def pack(self, a, mu, L, B, U_upper, M=None, R=None) -> np.ndarray:
        """Inverse of unpack for initial values (L, M with positive diagonals > δ)."""
        def tri_raw(F, tri, diag_idx):
            raw = F[:, tri[0], tri[1]].copy()
            raw[:, diag_idx] = np.log(np.maximum(raw[:, diag_idx] - DIAG_FLOOR, 1e-6))
            return raw.reshape(-1)

        parts = [np.asarray(a, float), np.asarray(mu, float).reshape(-1),
                 tri_raw(L, self.tri_p, self.diag_p), np.asarray(B, float).reshape(-1),
                 U_upper[:, self.up_d[0], self.up_d[1]].reshape(-1)]
        if self.likelihood:
            parts.append(tri_raw(M, self.tri_d, self.diag_d))
        if self.quadratic:
            R = np.eye(self.d) if R is None else R
            parts.append(tri_raw(R[None], self.tri_d, self.diag_d))
        return np.concatenate(parts)

    def tri_grad(self, G: np.ndarray, F: np.ndarray, tri, diag_idx) -> np.ndarray:
        """Gradient w.r.t. the raw triangular parameters, given dJ/dF (K, n, n)."""
        g = G[:, tri[0], tri[1]].copy()
        g[:, diag_idx] *= F[:, tri[0], tri[1]][:, diag_idx] - DIAG_FLOOR  # d(exp θ + δ)/dθ
        return g.reshape(-1)


# Arrays over (sample, dimension, component) use the layout (n, q, K): reductions over the short
# dimension axis become a few whole-slab additions, which numpy does far faster than a
# ufunc.reduce over a length-2 axis — this is what makes an evaluation take well under a ms.


def _sum_mid(a: np.ndarray) -> np.ndarray:
    """Sum of (n, q, K) over q, shape (n, K)."""
    out = a[:, 0].copy()
    for j in range(1, a.shape[1]):
        out += a[:, j]
    return out


def _lse_rows(logr: np.ndarray) -> np.ndarray:
    """Log Σ_k exp(logr[:, k]) for (n, K)."""
    m = logr[:, 0].copy()
    for k in range(1, logr.shape[1]):
        np.maximum(m, logr[:, k], out=m)
    return m + np.log(np.exp(logr - m[:, None]) @ np.ones(logr.shape[1]))


def _apply(T: np.ndarray, R: np.ndarray) -> np.ndarray:
    """out[i, a, k] = Σ_b T[k, a, b] R[i, b, k] for T (K, q, q), R (n, q, K)."""
    q = T.shape[1]
    out = np.empty_like(R)
    for a in range(q):
        acc = T[:, a, 0] * R[:, 0]
        for b in range(1, q):
            acc += T[:, a, b] * R[:, b]
        out[:, a] = acc
    return out


def _linear_all(Z: np.ndarray, T: np.ndarray) -> np.ndarray:
    """out[i, a, k] = Σ_b T[k, a, b] Z[i, b] in one GEMM, T (K, q, r), Z (n, r) → (n, q, K)."""
    K, q, r = T.shape
    return (Z @ T.transpose(2, 1, 0).reshape(r, q * K)).reshape(Z.shape[0], q, K)


def _outer_sum(S: np.ndarray, U: np.ndarray, W: np.ndarray) -> np.ndarray:
    """out[k, a, b] = Σ_i S[i, k] U[i, a, k] W[i, b, k], shape (K, q, q)."""
    SU = (S[:, None, :] * U).transpose(2, 1, 0)  # (K, q, n)
    return SU @ W.transpose(2, 0, 1)


def _gauss_terms(Z: np.ndarray, mu: np.ndarray, L: np.ndarray):
    """Log N(z_i; μ_k, L Lᵀ) (n, K), whitened residuals zz (n, p, K) and L⁻¹ (K, p, p)."""
    K, p = mu.shape
    Linv = np.linalg.inv(L)
    c = np.einsum("kab,kb->ak", Linv, mu)
    zz = _linear_all(Z, Linv) - c[None]  # L_k⁻¹ (z − μ_k)
    logdet = 2.0 * np.log(np.diagonal(L, axis1=1, axis2=2)).sum(axis=1)
    logN = -0.5 * (p * LOG2PI + logdet)[None] - 0.5 * _sum_mid(zz * zz)
    return logN, zz, Linv


def _chol_grad(s: np.ndarray, zz: np.ndarray, Linv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Given s_ik = dJ/dlogN_ik, return dJ/dμ (K, p) and dJ/dL (K, p, p) (lower part valid).

    d logN/dμ = L⁻ᵀ zz, d logN/dL = L⁻ᵀ zz zzᵀ − L⁻ᵀ (lower triangle: the diagonal 1/L_jj).
    """
    w = _apply(np.swapaxes(Linv, 1, 2), zz)  # L⁻ᵀ zz = Σ⁻¹ (z − μ)
    n = zz.shape[0]
    g_mu = (np.ones(n) @ (s[:, None, :] * w).reshape(n, -1)).reshape(-1, s.shape[1]).T
    g_L = _outer_sum(s, w, zz) - s.sum(axis=0)[:, None, None] * np.swapaxes(Linv, 1, 2)
    return g_mu, g_L


def objective(theta: np.ndarray, lay: Layout, Z: np.ndarray, V: np.ndarray, eps: float,
              lik_weight: float, weights: np.ndarray | None = None,
              slow_weight: float = 1.0) -> tuple[float, np.ndarray]:
    """Objective value and exact gradient (see module docstring).

    ``weights`` (n,), mean 1, weight each sample's velocity error in the "mse" objective
    (None: all 1); the likelihood terms stay unweighted. ``slow_weight`` κ ≥ 1 weights the part
    of the error along the demonstrated direction by κ where the model is slower than the demo
    (e·v̂ < 0): ‖e‖² + (κ − 1)·min(e·v̂, 0)², C¹ in e, symmetric for κ = 1.
    """
    P = lay.unpack(theta, eps)
    n, d = V.shape
    K = lay.K
    X = Z[:, :d]
    a = P["a"]
    log_pi = a - (a.max() + np.log(np.exp(a - a.max()).sum()))
    pi = np.exp(log_pi)
    logN, zz, Linv = _gauss_terms(Z, P["mu"], P["L"])
    A = P["A"]
    Y = _linear_all(X, A)  # A_k x_i, (n, d, K)
    grad = np.zeros_like(theta)
    if lay.likelihood:
        res = V[:, :, None] - Y
        Minv = np.linalg.inv(P["M"])
        uu = _apply(Minv, res)
        logdet = 2.0 * np.log(np.diagonal(P["M"], axis1=1, axis2=2)).sum(axis=1)
        logNv = -0.5 * (d * LOG2PI + logdet)[None] - 0.5 * _sum_mid(uu * uu)
        logr = log_pi[None] + logN + logNv
        lse = _lse_rows(logr)
        J = -lse.mean()
        s = -np.exp(logr - lse[:, None]) / n
        wv = _apply(np.swapaxes(Minv, 1, 2), uu)  # M⁻ᵀ u
        # d logNv/dA = M⁻ᵀ u xᵀ (residual v − A x)
        G_A = ((s[:, None, :] * wv).reshape(n, d * K).T @ X).reshape(d, K, d).transpose(1, 0, 2)
        G_M = _outer_sum(s, wv, uu) - s.sum(axis=0)[:, None, None] * np.swapaxes(Minv, 1, 2)
        grad[lay.slices["M"]] = lay.tri_grad(G_M, P["M"], lay.tri_d, lay.diag_d)
    else:
        logr = log_pi[None] + logN
        lse = _lse_rows(logr)
        h = np.exp(logr - lse[:, None])
        hY = h[:, None, :] * Y
        f = (hY.reshape(n * d, K) @ np.ones(K)).reshape(n, d)
        e = f - V
        if slow_weight != 1.0:
            # Expectile-like: penalise being slower than the demo more than being faster.
            spd = np.sqrt((V * V).sum(axis=1))
            vhat = V / np.where(spd > 0, spd, 1.0)[:, None]
            par = np.minimum((e * vhat).sum(axis=1), 0.0)
            e_eff = e + (slow_weight - 1.0) * par[:, None] * vhat  # ½ dJ_i/de_i
        else:
            e_eff = e
        if weights is not None:
            e_eff = e_eff * weights[:, None]
        J = float((e_eff * e).sum() / n) - lik_weight * lse.mean()
        g = 2.0 * e_eff / n
        G_A = ((h[:, None, :] * g[:, :, None]).reshape(n, d * K).T @ X).reshape(d, K, d)
        G_A = G_A.transpose(1, 0, 2)
        q = _sum_mid(g[:, :, None] * Y)
        s = h * (q - ((h * q) @ np.ones(K))[:, None]) - (lik_weight / n) * h
    g_logpi = s.sum(axis=0)
    grad[lay.slices["a"]] = g_logpi - pi * g_logpi.sum()
    g_mu, g_L = _chol_grad(s, zz, Linv)
    grad[lay.slices["mu"]] = g_mu.reshape(-1)
    grad[lay.slices["L"]] = lay.tri_grad(g_L, P["L"], lay.tri_p, lay.diag_p)
    if lay.quadratic:
        # A = Q N, Q = P⁻¹: dJ/dN = Q G_A; dJ/dP = −Q (Σ_k G_A N_kᵀ) Q; dJ/dR = (G_P + G_Pᵀ) R.
        # N depends on P through −εP: dJ/dP gains −ε Σ_k dJ/dN_k.
        Q = P["Q"]
        G_A = Q[None] @ G_A  # now dJ/dN
        G_P = -np.einsum("kab,kcb->ac", G_A, P["N"]) @ Q - eps * G_A.sum(axis=0)
        G_R = ((G_P + G_P.T) @ P["R"])[None]
        grad[lay.slices["R"]] = lay.tri_grad(G_R, P["R"][None], lay.tri_d, lay.diag_d)
    B = P["B"]
    grad[lay.slices["B"]] = (-(G_A + np.swapaxes(G_A, 1, 2)) @ B).reshape(-1)
    G_U = G_A - np.swapaxes(G_A, 1, 2)
    grad[lay.slices["U"]] = G_U[:, lay.up_d[0], lay.up_d[1]].reshape(-1)
    return float(J), grad


def responsibilities(Z: np.ndarray, priors: np.ndarray, mu: np.ndarray, L: np.ndarray):
    """h_ik of the gating mixture, shape (n, K)."""
    logN, _, _ = _gauss_terms(Z, mu, L)
    logr = np.log(priors)[None] + logN
    return np.exp(logr - _lse_rows(logr)[:, None])
