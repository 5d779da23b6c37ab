"""GMR: closed-form conditional of one Gaussian, arbitrary conditioning subsets, fast path."""

import numpy as np
import pytest

from taskgames.learn import GMR, fit_gmm


def _random_spd(rng, D):
    Q = rng.normal(size=(D, D))
    return Q @ Q.T + D * np.eye(D)


def test_single_gaussian_matches_closed_form_conditional():
    rng = np.random.default_rng(0)
    D = 5
    mu = rng.normal(size=D)
    S = _random_spd(rng, D)
    i, o = [0, 3, 1], [4, 2]
    g = GMR(np.ones(1), mu[None], S[None], i, o)
    x = rng.normal(size=(7, 3))
    Sii = S[np.ix_(i, i)]
    Soi = S[np.ix_(o, i)]
    expect = mu[o] + (x - mu[i]) @ np.linalg.solve(Sii, Soi.T)
    mean, cov = g.predict(x, return_cov=True)
    np.testing.assert_allclose(mean, expect, rtol=1e-10, atol=1e-10)
    expect_cov = S[np.ix_(o, o)] - Soi @ np.linalg.solve(Sii, Soi.T)
    np.testing.assert_allclose(cov, np.broadcast_to(expect_cov, (7, 2, 2)), rtol=1e-10)
    np.testing.assert_allclose(g.predict_one(x[2]), expect[2], rtol=1e-10)


@pytest.mark.parametrize("K", [2, 8])
def test_fast_path_equals_batch_path(K):
    rng = np.random.default_rng(K)
    Y = rng.normal(size=(400, 10)) @ rng.normal(size=(10, 10))
    pri, mu, cov = fit_gmm(Y, K, random_state=0)
    g = GMR(pri, mu, cov, list(range(7)), [7, 8, 9])
    X = rng.normal(size=(20, 7)) * 3
    batch = g.predict(X)
    fast = np.array([g.predict_one(x) for x in X])
    np.testing.assert_allclose(fast, batch, rtol=1e-9, atol=1e-9)
    h = g.responsibilities(X)
    np.testing.assert_allclose(h.sum(axis=1), 1.0)


def test_far_query_stays_finite():
    # Log-domain weights: a point far from every component still gets the nearest one's answer.
    rng = np.random.default_rng(1)
    Y = rng.normal(size=(200, 4))
    g = GMR(*fit_gmm(Y, 3, random_state=0), [0, 1], [2, 3])
    assert np.all(np.isfinite(g.predict_one(np.array([1e4, -1e4]))))


def test_overlapping_indices_rejected():
    with pytest.raises(ValueError, match="overlap"):
        GMR(np.ones(1), np.zeros((1, 3)), np.eye(3)[None], [0, 1], [1, 2])
