"""GeoGMM / ExtGMM / ThGMM behaviour, rollout inputs, files."""

import numpy as np
import pytest

from taskgames.learn import (
    SEDS,
    ExtGMM,
    GeoGMM,
    StableExtGMM,
    ThGMM,
    load_model,
)


def _stop_and_go(rng, n=600):
    """1-D motion that stops while the feature is low and moves (v = 0.5) while it is high."""
    x = rng.uniform(0, 1, size=(n, 1))
    rho = np.where(rng.random((n, 1)) < 0.5, 0.1, 0.9) + 0.02 * rng.normal(size=(n, 1))
    v = np.where(rho > 0.5, 0.5, 0.0) + 0.01 * rng.normal(size=(n, 1))
    return x, v, rho


def test_ext_gmm_reproduces_feature_dependent_behaviour_geo_cannot():
    rng = np.random.default_rng(0)
    x, v, rho = _stop_and_go(rng)
    ext = ExtGMM(n_components=4).fit(x, v, features=rho)
    geo = GeoGMM(n_components=4).fit(x, v)
    xq = np.linspace(0.1, 0.9, 9)[:, None]
    low, high = np.full_like(xq, 0.1), np.full_like(xq, 0.9)
    np.testing.assert_allclose(ext.predict(xq, features=low), 0.0, atol=0.05)
    np.testing.assert_allclose(ext.predict(xq, features=high), 0.5, atol=0.05)
    # Geometry alone sees both behaviours at the same x and can only average them.
    assert np.abs(geo.predict(xq) - 0.25).max() < 0.1
    # Rollout: ExtGMM waits while the feature is low, then moves.
    traj = ext.rollout([0.2], dt=0.01, n_steps=100,
                       features=lambda t, x: np.array([0.1 if t < 0.5 else 0.9]))
    assert abs(traj[50, 0] - 0.2) < 0.02 and traj[-1, 0] > 0.4


def test_geo_gmm_recovers_known_linear_system():
    rng = np.random.default_rng(1)
    A, b = np.array([[-1.0, 0.5], [-0.5, -2.0]]), np.array([0.3, -0.2])
    X = rng.uniform(-1, 1, size=(400, 2))
    m = GeoGMM(n_components=1).fit(X, X @ A.T + b)
    np.testing.assert_allclose(m.gmr_.weights_[0], A, atol=1e-4)  # reg_covar shrinks a little
    np.testing.assert_allclose(m.gmr_.offsets_[0], b, atol=1e-4)
    assert m.score(X, X @ A.T + b) > 0.999


def test_thgmm_gates_on_threshold_and_ignores_features_for_motion():
    rng = np.random.default_rng(2)
    X = rng.uniform(-1, 1, size=(200, 2))
    R = rng.uniform(0, 1, size=(200, 2))
    m = ThGMM(n_components=2, feature_index=1, threshold=0.6).fit(X, -X, features=R)
    assert m.gate(np.array([[0.0, 0.7], [0.9, 0.5]])).tolist() == [True, False]
    assert m.gate_one(np.array([0.0, 0.6])) is True
    np.testing.assert_allclose(m.predict(X[:5], features=R[:5]), m.predict(X[:5]))
    below = ThGMM(n_components=2, threshold=0.3, above=False).fit(X, -X, features=R)
    assert below.gate(np.array([[0.2, 0.0]])).tolist() == [True]
    with pytest.raises(ValueError, match="feature_index=1"):
        ThGMM(feature_index=1).fit(X, -X).gate(np.zeros((1, 1)))


def _fit_all(rng):
    X = [rng.uniform(-1, 1, size=(60, 2)) for _ in range(3)]
    R = [rng.uniform(0, 1, size=(60, 1)) for _ in range(3)]
    V = [-x * (0.5 + r) for x, r in zip(X, R, strict=True)]
    return [
        (GeoGMM(n_components=2).fit(X, V), None),
        (ExtGMM(n_components=2).fit(X, V, features=R, feature_names=["liquid_height"]), R),
        (ThGMM(n_components=2, threshold=0.5).fit(X, V, features=R), R),
        (SEDS(n_components=2, max_iter=30).fit(X, V, target=[0.0, 0.0]), None),
        (StableExtGMM(n_components=2, max_iter=30).fit(X, V, features=R), R),
        (SEDS(n_components=2, objective="likelihood", max_iter=30).fit(X, V), None),
    ], np.vstack(X), np.vstack(R)


def test_fast_path_equals_batch_and_save_load_round_trip(tmp_path):
    rng = np.random.default_rng(3)
    models, X, R = _fit_all(rng)
    for m, feats in models:
        Rq = R if feats is not None else None
        batch = m.predict(X, features=Rq)
        fast = np.array([m.velocity(X[i], None if Rq is None else Rq[i]) for i in range(len(X))])
        np.testing.assert_allclose(fast, batch, rtol=1e-9, atol=1e-12)
        path = m.save(tmp_path / f"{type(m).__name__}.npz")
        back = load_model(path)
        assert type(back) is type(m)
        assert back.get_params() == m.get_params()
        np.testing.assert_array_equal(back.predict(X, features=Rq), batch)
        np.testing.assert_array_equal(type(m).load(path).priors_, m.priors_)
        if hasattr(m, "target_"):
            np.testing.assert_array_equal(back.target_, m.target_)
    ext = load_model(tmp_path / "ExtGMM.npz")
    assert ext.feature_names_.tolist() == ["liquid_height"]
    with pytest.raises(ValueError, match="holds a ExtGMM, not a SEDS"):
        SEDS.load(tmp_path / "ExtGMM.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(2))
    with pytest.raises(ValueError, match="not a taskgames.learn model"):
        load_model(tmp_path / "other.npz")


def test_rollout_feature_forms_agree():
    rng = np.random.default_rng(4)
    models, _, _ = _fit_all(rng)
    ext = models[1][0]
    rho = np.full((20, 1), 0.7)
    a = ext.rollout([0.5, -0.5], dt=0.05, n_steps=20, features=rho)
    b = ext.rollout([0.5, -0.5], dt=0.05, n_steps=20, features=lambda t, x: np.array([0.7]))
    assert a.shape == (21, 2)
    np.testing.assert_allclose(a, b)
    with pytest.raises(ValueError, match="needs features"):
        ext.rollout([0.5, -0.5], dt=0.05, n_steps=20)
    with pytest.raises(ValueError, match=r"features must have 1 column\(s\)"):
        ext.rollout([0.5, -0.5], dt=0.05, n_steps=20, features=np.zeros((20, 2)))
    with pytest.raises(ValueError, match="10 rows for n_steps=20"):
        ext.rollout([0.5, -0.5], dt=0.05, n_steps=20, features=rho[:10])


def test_log_likelihood_prefers_the_training_relation():
    rng = np.random.default_rng(5)
    X = rng.uniform(-1, 1, size=(300, 2))
    R = rng.uniform(0, 1, size=(300, 1))
    V = -X * (0.5 + R)
    for m, feats in ((GeoGMM(n_components=2).fit(X, V), None),
                     (ExtGMM(n_components=2).fit(X, V, features=R), R),
                     (SEDS(n_components=2, max_iter=40).fit(X, V, target=[0, 0]), None)):
        good = m.log_likelihood(X, V, features=feats)
        bad = m.log_likelihood(X, rng.permutation(V), features=feats)
        assert np.isfinite(good) and good > bad


def test_pooled_fits_keep_a_valid_mixture_and_round_trip(tmp_path):
    rng = np.random.default_rng(4)
    x, v, rho = _stop_and_go(rng)
    one = ExtGMM(n_components=3, random_state=1).fit(x, v, features=rho)
    pooled = ExtGMM(n_components=3, random_state=1, n_fits=3).fit(x, v, features=rho)
    assert pooled.priors_.shape == (9,)
    assert pooled.priors_.sum() == pytest.approx(1.0)
    # The first of the pooled fits is the single fit, at a third of its weight.
    np.testing.assert_allclose(pooled.priors_[:3], one.priors_ / 3)
    np.testing.assert_allclose(pooled.means_[:3], one.means_)
    # Pooling still reproduces the feature-dependent motion.
    assert pooled.velocity([0.5], [0.9])[0] == pytest.approx(0.5, abs=0.05)
    assert pooled.velocity([0.5], [0.1])[0] == pytest.approx(0.0, abs=0.05)
    back = load_model(pooled.save(tmp_path / "pooled.npz"))
    assert back.get_params()["n_fits"] == 3
    np.testing.assert_array_equal(back.predict(x, features=rho), pooled.predict(x, features=rho))
    with pytest.raises(ValueError, match="n_fits must be >= 1"):
        GeoGMM(n_fits=0).fit(x, v)
