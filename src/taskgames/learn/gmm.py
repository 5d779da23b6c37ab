"""Gaussian mixture over joint data (ξ, ρ, ξ̇), fitted by EM with k-means++ initialisation."""

from __future__ import annotations

import logging
import warnings

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture

from taskgames.learn.threads import one_blas_thread
from taskgames.learn.validation import as_2d, check_n_samples, constant_columns

log = logging.getLogger(__name__)


def fit_gmm(
    Y: np.ndarray,
    n_components: int,
    *,
    reg_covar: float = 1e-6,
    random_state: int | None = 0,
    max_iter: int = 200,
    n_init: int = 1,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fit a full-covariance GMM to joint samples.

    Parameters
    ----------
    Y : ndarray, shape (n_samples, n_dims)
        Joint samples, e.g. ``np.hstack([X, R, X_dot])``.
    n_components : int
    reg_covar : float
        Added to every covariance diagonal (relative to each column's variance, so the same value
        works in metres and millimetres). This is the standard cure for constant dimensions and
        singular covariances.
    random_state : int or None
        Seed for k-means++ and EM.

    Returns
    -------
    priors : ndarray, shape (n_components,)
    means : ndarray, shape (n_components, n_dims)
    covariances : ndarray, shape (n_components, n_dims, n_dims)
    """
    Y = as_2d(Y, "joint data")
    check_n_samples(Y.shape[0], n_components)
    if reg_covar < 0:
        raise ValueError(f"reg_covar must be >= 0, got {reg_covar!r}")
    const = constant_columns(Y)
    if const.size:
        log.info("constant dimension(s) %s: kept non-singular by reg_covar", const.tolist())
    # EM runs on standardised columns: reg_covar then means the same thing whatever the units.
    center = Y.mean(axis=0)
    scale = Y.std(axis=0)
    scale[scale <= 1e-12 * np.maximum(np.abs(center), 1.0)] = 1.0
    Z = (Y - center) / scale
    gm = GaussianMixture(
        n_components=n_components,
        covariance_type="full",
        reg_covar=reg_covar,
        max_iter=max_iter,
        n_init=n_init,
        init_params="k-means++",
        random_state=random_state,
    )
    # Small matrices: BLAS threads only add synchronisation cost on a shared machine.
    with warnings.catch_warnings(), one_blas_thread():
        warnings.simplefilter("ignore", ConvergenceWarning)
        try:
            gm.fit(Z)
        except ValueError as exc:
            raise ValueError(
                f"EM failed on data of shape {Y.shape} ({exc}); the covariance became singular: "
                "raise reg_covar (e.g. 1e-4), lower n_components, or remove duplicate samples"
            ) from exc
    priors = gm.weights_.copy()
    means = gm.means_ * scale + center
    covs = gm.covariances_ * np.outer(scale, scale)[None]
    return priors, means, covs


def gmm_log_likelihood(
    Y: np.ndarray, priors: np.ndarray, means: np.ndarray, covariances: np.ndarray
) -> np.ndarray:
    """Per-sample log density of a full-covariance mixture, shape (n_samples,)."""
    Y = np.atleast_2d(Y)
    L = np.linalg.cholesky(covariances)
    diff = Y[:, None, :] - means[None]  # (n, K, D)
    z = np.linalg.solve(L[None], diff[..., None])[..., 0]
    logdet = 2.0 * np.log(np.diagonal(L, axis1=1, axis2=2)).sum(axis=1)
    D = Y.shape[1]
    logp = (
        np.log(priors)[None]
        - 0.5 * (D * np.log(2 * np.pi) + logdet)[None]
        - 0.5 * np.einsum("nkd,nkd->nk", z, z)
    )
    m = logp.max(axis=1, keepdims=True)
    return (m + np.log(np.exp(logp - m).sum(axis=1, keepdims=True)))[:, 0]
