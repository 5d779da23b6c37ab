"""The asymmetric velocity error (slow_weight κ) and sample weights of the SEDS "mse" objective."""

import numpy as np
import pytest
from scipy.optimize import approx_fprime

from taskgames.learn import SEDS, StableExtGMM
from taskgames.learn.seds_core import Layout, objective


@pytest.mark.parametrize("quadratic", [False, True])
def test_gradient_is_exact_with_slow_weight_and_sample_weights(quadratic):
    rng = np.random.default_rng(4)
    lay = Layout(3, 2, 3, False, quadratic=quadratic)
    Z, V = rng.normal(size=(50, 3)), rng.normal(size=(50, 2))
    V[7] = 0.0  # a sample at rest: no direction, the plain squared error
    w = rng.uniform(0, 2, size=50)
    w *= 50 / w.sum()
    theta = 0.5 * rng.normal(size=lay.size)

    def f(t):
        return objective(t, lay, Z, V, 1e-3, 0.05, w, 3.0)

    _, g = f(theta)
    num = approx_fprime(theta, lambda t: f(t)[0], 1e-6)
    np.testing.assert_allclose(g, num, atol=2e-5 * max(1.0, np.abs(num).max()))


def test_slow_weight_one_and_unit_weights_are_the_plain_mse():
    rng = np.random.default_rng(5)
    lay = Layout(2, 2, 2, False)
    Z, V = rng.normal(size=(30, 2)), rng.normal(size=(30, 2))
    theta = 0.3 * rng.normal(size=lay.size)
    J0, g0 = objective(theta, lay, Z, V, 1e-3, 0.02)
    J1, g1 = objective(theta, lay, Z, V, 1e-3, 0.02, np.ones(30), 1.0)
    assert J0 == J1 and np.array_equal(g0, g1)
    # κ > 1 only adds where the model is slower than the demonstration: J can only grow.
    J2, _ = objective(theta, lay, Z, V, 1e-3, 0.02, None, 4.0)
    assert J2 > J0


def _two_speed_demos():
    """Straight demos into the origin along the same ray, one twice as fast as the other."""
    s = np.linspace(1.0, 0.0, 100)[:, None]
    x = s * np.array([[4.0, 1.0]])
    X = [x, x + [0.0, 0.05]]
    V = [-1.0 * x, -2.0 * (x + [0.0, 0.05])]
    return X, V


def test_a_larger_slow_weight_fits_the_faster_demonstration():
    """κ > 1 moves the field toward the faster of two demos over one path (docs/learning.md):
    the speed along the path grows with κ, and the guarantee is untouched."""
    X, V = _two_speed_demos()
    speeds = []
    for kappa in (1.0, 4.0):
        m = SEDS(n_components=1, max_iter=200, lik_weight=0.0, slow_weight=kappa,
                 lyapunov_metric="learned").fit(X, V, target=[0.0, 0.0])
        assert m.max_eigenvalue() < 0
        speeds.append(np.linalg.norm(m.predict(X[0][:90]), axis=1).mean())
        demo_slow = np.linalg.norm(V[0][:90], axis=1).mean()
    # κ = 1: between the two demos' speeds (1x and 2x); κ = 4: faster than that.
    assert demo_slow < speeds[0] < 2 * demo_slow
    assert speeds[1] > 1.05 * speeds[0]


def test_sample_weights_pull_the_fit_toward_the_weighted_demo():
    X, V = _two_speed_demos()
    fast = [np.zeros(100), np.ones(100)]
    m = SEDS(n_components=1, max_iter=200, lik_weight=0.0).fit(X, V, target=[0.0, 0.0],
                                                                   sample_weight=fast)
    ratio = np.linalg.norm(m.predict(X[1][:90]), axis=1) / np.linalg.norm(V[1][:90], axis=1)
    np.testing.assert_allclose(ratio, 1.0, atol=0.05)


@pytest.mark.parametrize(("weights", "match"), [
    (np.ones(5), "sample_weight has 5 value"),
    (-np.ones(200), "finite, >= 0"),
    (np.zeros(200), "finite, >= 0"),
    (np.full(200, np.nan), "finite, >= 0"),
    (["a"] * 200, "must be numbers"),
])
def test_bad_sample_weights_are_named(weights, match):
    X, V = _two_speed_demos()
    with pytest.raises(ValueError, match=match):
        SEDS(n_components=1, max_iter=5).fit(X, V, sample_weight=weights)


@pytest.mark.parametrize("kappa", [0.0, -1.0, np.nan, np.inf])
def test_bad_slow_weight_is_named(kappa):
    X, V = _two_speed_demos()
    with pytest.raises(ValueError, match="slow_weight must be a finite number > 0"):
        SEDS(n_components=1, max_iter=5, slow_weight=kappa).fit(X, V)
    R = [np.linspace(0, 1, 100)[:, None]] * 2
    with pytest.raises(ValueError, match="slow_weight"):
        StableExtGMM(n_components=1, max_iter=5, slow_weight=kappa).fit(X, V, features=R)
