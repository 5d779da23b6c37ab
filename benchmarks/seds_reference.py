"""SEDS training speed side by side with a reference SEDS in the published formulation.

    .venv/bin/python benchmarks/seds_reference.py [--shapes Angle,CShape,...] [--max-iter 1000]
        [--json]

**The reference** (class ``ReferenceSEDS``, written for this benchmark, not a third-party
package): SEDS as published by Khansari-Zadeh & Billard (IEEE T-RO 2011) and solved as its
MATLAB toolbox's MSE solver does — a constrained nonlinear program over the GMM's own
parameters, with exact gradients of objective and constraints:

* parameters: the priors π_k (bounds [0, 1], equality Σ π_k = 1), the position means μ_ξ,k and
  the Cholesky factor of every full joint covariance Σ_k over (ξ, ξ̇);
* A_k = Σ_ξ̇ξ,k Σ_ξ,k⁻¹ and μ_ξ̇,k = A_k μ_ξ,k (target at the origin), GMR f(ξ) = Σ h_k A_k ξ;
* objective: the velocity MSE ½ mean ‖f(ξ_i) − ξ̇_i‖² (the reference protocol's, no
  likelihood term);
* stability as K·d nonlinear inequality constraints: every eigenvalue of A_k + A_kᵀ ≤ −2ε;
* solved with scipy's SLSQP (sequential quadratic programming, as the toolbox's ``fmincon``),
  objective and constraint gradients by reverse-mode autodiff (``autograd``), as the issue's
  reference implementation used autodiff;
* the same data, frame (shifted to the target, one scalar scale for positions and one for
  velocities), EM start and stable least-squares A_k of ``taskgames.learn.SEDS`` (so both
  start from the same feasible point and only the solver and parameterisation differ).

Both fits run in one process under one BLAS thread (``threadpoolctl``); the figure is process
CPU time per fit (EM initialisation included for both), median over the shapes, and its ratio.
Accuracy of both is measured with the same ``taskgames.experiments.lasa.evaluate``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy.optimize import minimize

from taskgames.experiments import lasa


def _ag():
    import autograd
    import autograd.numpy as anp

    return autograd, anp


class ReferenceSEDS:
    """SEDS in the published parameterisation, SLSQP with autodiff gradients (see module doc).

    Parameters
    ----------
    n_components : int
    max_iter : int
        SLSQP iterations.
    eps : float
        Margin: eigenvalues of A_k + A_kᵀ ≤ −2ε (scaled units).
    random_state : int
        Seed of the EM start.
    """

    def __init__(self, n_components: int = 6, max_iter: int = 1000, eps: float = 1e-3,
                 random_state: int = 0, tol: float = 1e-9) -> None:
        self.n_components, self.max_iter, self.eps = n_components, max_iter, eps
        self.random_state, self.tol = random_state, tol

    # parameter vector: [π (K), μ_ξ (K·d), lower-triangular Cholesky of Σ_k (K·D(D+1)/2)]
    def _unpack(self, theta, anp):
        K, d = self.n_components, self.d_
        D = 2 * d
        pri = theta[:K]
        mu = anp.reshape(theta[K:K + K * d], (K, d))
        raw = anp.reshape(theta[K + K * d:], (K, -1))
        # Build L_k from its lower-triangular entries (autograd-friendly: a sum of outer masks).
        L = anp.einsum("kt,tab->kab", raw, self._masks)
        Sig = anp.einsum("kab,kcb->kac", L, L) + 1e-8 * np.eye(D)[None]
        Sxx = Sig[:, :d, :d]
        Svx = Sig[:, d:, :d]
        A = anp.einsum("kab,kbc->kac", Svx, anp.linalg.inv(Sxx))
        return pri, mu, Sxx, A

    def _gmr(self, theta, X, anp):
        pri, mu, Sxx, A = self._unpack(theta, anp)
        d = self.d_
        Sinv = anp.linalg.inv(Sxx)
        diff = X[:, None, :] - mu[None]  # (n, K, d)
        maha = anp.einsum("nka,kab,nkb->nk", diff, Sinv, diff)
        logdet = anp.log(anp.linalg.det(Sxx))
        logp = anp.log(anp.maximum(pri, 1e-300))[None] - 0.5 * (maha + logdet[None]
                                                                 + d * np.log(2 * np.pi))
        m = anp.max(logp, axis=1, keepdims=True)
        w = anp.exp(logp - m)
        h = w / anp.sum(w, axis=1, keepdims=True)
        f = anp.einsum("nk,kab,nb->na", h, A, X)
        return f

    def fit(self, X, V, target=None):
        """Fit to demos: X, V lists of (n_i, d) arrays; target default: mean of the last points."""
        autograd, anp = _ag()
        self.target_ = np.mean([x[-1] for x in X], axis=0) if target is None else target
        Xs = np.vstack(X) - self.target_
        Vs = np.vstack(V)
        self.sx_ = float(np.sqrt((Xs ** 2).sum(1).mean()))
        self.sv_ = float(np.sqrt((Vs ** 2).sum(1).mean()))
        Z, W = Xs / self.sx_, Vs / self.sv_
        K, d = self.n_components, Z.shape[1]
        self.d_ = d
        D = 2 * d
        tri = np.tril_indices(D)
        self._masks = np.zeros((len(tri[0]), D, D))
        self._masks[np.arange(len(tri[0])), tri[0], tri[1]] = 1.0
        theta0 = self._init(Z, W, K, d)
        n = Z.shape[0]

        def obj(th):
            e = self._gmr(th, Z, anp) - W
            return 0.5 * anp.sum(e * e) / n

        def cons(th):  # ≥ 0 for SLSQP: −(eigenvalues of A_k + A_kᵀ) − 2ε
            _, _, _, A = self._unpack(th, anp)
            S = A + anp.transpose(A, (0, 2, 1))
            lam = anp.linalg.eigh(S)[0]
            return anp.reshape(-lam - 2 * self.eps, (-1,))

        bounds = [(0.0, 1.0)] * K + [(None, None)] * (len(theta0) - K)
        res = minimize(autograd.value_and_grad(obj), theta0, jac=True, method="SLSQP",
                       bounds=bounds,
                       constraints=[{"type": "ineq", "fun": cons, "jac": autograd.jacobian(cons)},
                                    {"type": "eq", "fun": lambda th: np.sum(th[:K]) - 1.0,
                                     "jac": lambda th: np.r_[np.ones(K), np.zeros(len(th) - K)]}],
                       options={"maxiter": self.max_iter, "ftol": self.tol})
        self.theta_, self.n_iter_, self.status_ = res.x, int(res.nit), str(res.message)
        return self

    def _init(self, Z, W, K, d):
        """The start of taskgames.learn.SEDS (its own ``_init``): EM on (ξ, ξ̇), stable
        least-squares A_k, completed to joint covariances."""
        from taskgames.learn import SEDS
        from taskgames.learn.seds_core import Layout, responsibilities

        lay = Layout(K, d, d, False)
        ours = SEDS(n_components=K, random_state=self.random_state, eps=self.eps)
        P = lay.unpack(ours._init(Z, W, lay, [len(Z)]), self.eps)
        pri = np.exp(P["a"] - P["a"].max())
        pri /= pri.sum()
        mu, L, A = P["mu"], P["L"], P["A"]
        Sz = L @ np.swapaxes(L, 1, 2)
        h = responsibilities(Z, pri, mu, L)
        # Joint covariance with Σ_ξ̇ξ = A Σ_ξ and a residual block: positive definite.
        res = W[:, None, :] - np.einsum("kab,nb->nka", A, Z)
        S = np.einsum("nk,nka,nkb->kab", h, res, res) / h.sum(0)[:, None, None] + 1e-4 * np.eye(d)
        D = 2 * d
        Sig = np.empty((K, D, D))
        Sig[:, :d, :d] = Sz
        Sig[:, d:, :d] = A @ Sz
        Sig[:, :d, d:] = np.swapaxes(A @ Sz, 1, 2)
        Sig[:, d:, d:] = A @ Sz @ np.swapaxes(A, 1, 2) + S
        Lf = np.linalg.cholesky(Sig)
        tri = np.tril_indices(D)
        return np.concatenate([pri, mu.reshape(-1), Lf[:, tri[0], tri[1]].reshape(-1)])

    def predict(self, X):
        """Velocities at positions X, shape (n, d) → (n, d), world units."""
        Z = (np.atleast_2d(X) - self.target_) / self.sx_
        return np.asarray(self._gmr(self.theta_, Z, np)) * self.sv_

    def rollout(self, x0, *, dt, n_steps):
        """Explicit Euler from x0, shape (n_steps + 1, d)."""
        traj = np.empty((n_steps + 1, len(x0)))
        traj[0] = x = np.asarray(x0, float)
        for i in range(n_steps):
            x = x + dt * self.predict(x[None])[0]
            traj[i + 1] = x
        return traj

    def max_eigenvalue(self) -> float:
        """Largest eigenvalue of A_k + A_kᵀ over k (< 0: stable)."""
        _, _, _, A = self._unpack(self.theta_, np)
        return float(np.linalg.eigvalsh(A + np.swapaxes(A, 1, 2)).max())


def fit_both(name: str, protocol: lasa.Protocol, max_iter: int) -> dict:
    """Ours (``protocol``) and the reference on one shape: CPU seconds and accuracy of each."""
    from taskgames.learn import SEDS

    demos = lasa.load_shape(name)
    X, V = lasa.training_data(demos, protocol)
    c0 = time.process_time()
    ours = SEDS(n_components=protocol.n_components, objective=protocol.objective,
                max_iter=protocol.max_iter, lik_weight=protocol.lik_weight,
                random_state=protocol.random_state, init=protocol.init, eps=protocol.eps,
                lyapunov_metric=protocol.lyapunov_metric,
                slow_weight=protocol.slow_weight).fit(X, V)
    c1 = time.process_time()
    ref = ReferenceSEDS(n_components=protocol.n_components, max_iter=max_iter,
                        eps=protocol.eps, random_state=protocol.random_state).fit(X, V)
    c2 = time.process_time()
    out = {"shape": name, "ours_cpu_s": c1 - c0, "ref_cpu_s": c2 - c1,
           "ref_iter": ref.n_iter_, "ref_status": ref.status_, "ref_max_eig": ref.max_eigenvalue(),
           "ours_max_eig": ours.max_eigenvalue()}
    for tag, m in (("ours", ours), ("ref", ref)):
        ev = lasa.evaluate(m, demos)
        out.update({f"{tag}_{k}": ev[k] for k in ("vrmse", "sea", "dtw", "reach_h", "reached_h")})
    return out


def main() -> None:
    from rich.console import Console
    from rich.table import Table
    from threadpoolctl import threadpool_limits

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", default=",".join(lasa.SHAPES))
    ap.add_argument("--protocol", default="default", choices=sorted(lasa.PROTOCOLS))
    ap.add_argument("--max-iter", type=int, default=1000, help="reference SLSQP iterations")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    proto = lasa.PROTOCOLS[args.protocol]
    rows = []
    with threadpool_limits(limits=1):
        for name in [s for s in args.shapes.split(",") if s]:
            rows.append(fit_both(name, proto, args.max_iter))
            if not args.json:
                r = rows[-1]
                Console().print(f"{name}: ours {r['ours_cpu_s']:.2f} s, reference "
                                f"{r['ref_cpu_s']:.2f} s ({r['ref_iter']} it., max eig "
                                f"{r['ref_max_eig']:.2g})")
    med_o = float(np.median([r["ours_cpu_s"] for r in rows]))
    med_r = float(np.median([r["ref_cpu_s"] for r in rows]))
    mean = {k: float(np.mean([r[k] for r in rows])) for k in rows[0]
            if k.endswith(("vrmse", "sea", "dtw"))}
    mean.update({k: int(sum(r[k] for r in rows)) for k in ("ours_reached_h", "ref_reached_h")})
    summary = {"protocol": args.protocol, "ref_max_iter": args.max_iter,
               "median_cpu_s": {"ours": med_o, "reference": med_r}, "ratio": med_r / med_o,
               "mean": mean, "shapes": rows}
    if args.json:
        print(json.dumps(summary, indent=2))
        return
    t = Table(title=f"SEDS fit CPU time, one BLAS thread, protocol {args.protocol} vs reference "
                    f"(SLSQP + autograd, ≤ {args.max_iter} it.)")
    for c in ("", "median CPU s", "vRMSE", "SEA", "DTW", "reached at T", "stable fits"):
        t.add_column(c)
    n = len(rows)
    for tag, name, med in (("ours", "ours", med_o), ("ref", "reference", med_r)):
        stable = sum(r[f"{tag}_max_eig"] < 0 for r in rows)
        t.add_row(name, f"{med:.3f}", f"{mean[tag + '_vrmse']:.2f}", f"{mean[tag + '_sea']:.0f}",
                  f"{mean[tag + '_dtw']:.0f}", f"{mean[tag + '_reached_h']}/{n}", f"{stable}/{n}")
    Console().print(t)
    Console().print(f"ratio reference / ours (median CPU): {med_r / med_o:.1f}x")


if __name__ == "__main__":
    main()
