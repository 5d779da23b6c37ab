"""Unconstrained GMM+GMR dynamical systems: geometry only, with features (eq. 9), thresholded.

None of these carries a stability guarantee and none has a target: they regress whatever the
demonstrations show (use :class:`~taskgames.learn.seds.SEDS` or
:class:`~taskgames.learn.stable_ext.StableExtGMM` when convergence must be guaranteed).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from taskgames.learn.base import DynamicalSystem
from taskgames.learn.gmm import fit_gmm
from taskgames.learn.validation import as_2d, check_features_vary


class _MixtureSystem(DynamicalSystem):
    """Shared constructor of the models fitted by EM on a joint GMM."""

    def __init__(self, n_components: int = 6, random_state: int | None = 0,
                 reg_covar: float = 1e-6, max_iter: int = 200, n_init: int = 1,
                 n_fits: int = 1) -> None:
        self.n_components = n_components
        self.random_state = random_state
        self.reg_covar = reg_covar
        self.max_iter = max_iter
        self.n_init = n_init
        self.n_fits = n_fits

    def _fit_joint(self, Y: np.ndarray) -> None:
        """EM on the joint samples Y (n, dims); ``n_fits`` > 1 pools that many mixtures."""
        if int(self.n_fits) < 1:
            raise ValueError(f"n_fits must be >= 1, got {self.n_fits!r}")
        parts = []
        for i in range(int(self.n_fits)):
            seed = None if self.random_state is None else self.random_state + i
            parts.append(fit_gmm(Y, self.n_components, reg_covar=self.reg_covar,
                                 random_state=seed, max_iter=self.max_iter,
                                 n_init=self.n_init))
        self.priors_ = np.concatenate([p[0] for p in parts]) / len(parts)
        self.means_ = np.concatenate([p[1] for p in parts])
        self.covariances_ = np.concatenate([p[2] for p in parts])


class GeoGMM(_MixtureSystem):
    """Geometry-only model ξ̇ = E[ξ̇ | ξ] (eq. 7) from a GMM over (ξ, ξ̇).

    Parameters
    ----------
    n_components : int
    random_state : int or None
        Seed for k-means++/EM.
    reg_covar : float
        Diagonal regulariser, relative to each (standardised) column's variance.
    max_iter : int
        EM iterations.
    n_init : int
        EM runs from different k-means++ starts; the one with the highest likelihood is kept.
    n_fits : int
        Mixtures fitted from different seeds and pooled into one (priors divided by
        ``n_fits``, so ``priors_`` has ``n_fits * n_components`` entries): the regression
        averages over EM's local optima instead of depending on one of them.
    """

    uses_features = False

    def fit(self, X, X_dot, features=None, feature_names: Sequence[str] | None = None):
        """Fit to states X (n, d) and velocities X_dot (n, d); both may be lists of demos.

        ``features`` is accepted for a uniform API and ignored.
        """
        X, X_dot, _, _ = self._prepare(X, X_dot, None)
        self._fit_joint(np.hstack([X, X_dot]))
        self._build()
        return self


class ExtGMM(_MixtureSystem):
    """The paper's model: ξ̇ = E[ξ̇ | ξ, ρ] (eq. 9) from a GMM over (ξ, ρ, ξ̇).

    Parameters are those of :class:`GeoGMM`. ``fit`` and ``predict`` need ``features=R`` with
    shape (n_samples, n_features).
    """

    uses_features = True

    def fit(self, X, X_dot, features=None, feature_names: Sequence[str] | None = None):
        """Fit to X (n, d), X_dot (n, d) and features (n, f); each may be a list of demos."""
        X, X_dot, R, _ = self._prepare(X, X_dot, features, feature_names)
        check_features_vary(R, feature_names)
        self._fit_joint(np.hstack([X, R, X_dot]))
        self._build()
        return self


class ThGMM(GeoGMM):
    """Geometry-only motion plus a user threshold on one feature that gates a discrete action.

    The velocity ignores features (it is :class:`GeoGMM`); :meth:`gate` says whether the action
    (e.g. opening the gripper, tilting to pour) is on: ``features[:, feature_index] >= threshold``
    (or ``<=`` with ``above=False``).

    Parameters
    ----------
    feature_index : int
        Column of ``features`` that is compared.
    threshold : float
        The user's threshold, in the feature's units.
    above : bool
        Gate is on when the feature is at or above (True) / at or below (False) the threshold.
    """

    uses_features = False

    def __init__(self, n_components: int = 6, feature_index: int = 0, threshold: float = 0.0,
                 above: bool = True, random_state: int | None = 0, reg_covar: float = 1e-6,
                 max_iter: int = 200) -> None:
        super().__init__(n_components, random_state, reg_covar, max_iter)
        self.feature_index = feature_index
        self.threshold = threshold
        self.above = above

    def fit(self, X, X_dot, features=None, feature_names: Sequence[str] | None = None):
        """Fit the geometry from X, X_dot; features (optional) only check ``feature_index``."""
        if not np.isfinite(self.threshold):
            raise ValueError(f"threshold must be a finite number, got {self.threshold!r}")
        super().fit(X, X_dot)
        if features is not None:
            R = np.vstack(features) if isinstance(features, list) else as_2d(features, "features")
            self._check_index(R.shape[1])
            self.n_features_ = R.shape[1]
        if feature_names is not None:
            self.feature_names_ = np.array(list(feature_names), dtype=str)
        return self

    def _check_index(self, n_features: int) -> None:
        if not 0 <= self.feature_index < n_features:
            raise ValueError(
                f"feature_index={self.feature_index} but features has {n_features} column(s); "
                f"pick a column 0..{n_features - 1}"
            )

    def gate(self, features) -> np.ndarray:
        """Discrete action on/off per row: features (n, f) or (f,) → bool array (n,)."""
        R = np.atleast_2d(np.asarray(features, dtype=np.float64))
        self._check_index(R.shape[1])
        v = R[:, self.feature_index]
        return v >= self.threshold if self.above else v <= self.threshold

    def gate_one(self, rho) -> bool:
        """Fast single-point gate for the control loop."""
        v = rho[self.feature_index]
        return bool(v >= self.threshold) if self.above else bool(v <= self.threshold)
