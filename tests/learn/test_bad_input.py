"""Bad input: regularised where that is standard, otherwise a ValueError naming problem and fix."""

import numpy as np
import pytest

from taskgames.learn import GMR, SEDS, ExtGMM, GeoGMM, StableExtGMM, load_demos


@pytest.fixture
def data():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(120, 2))
    R = rng.uniform(size=(120, 1))
    return X, -X, R


@pytest.mark.parametrize("bad", [np.nan, np.inf])
@pytest.mark.parametrize("where", ["X", "X_dot", "features"])
def test_nan_inf_rejected(data, bad, where):
    X, V, R = (a.copy() for a in data)
    {"X": X, "X_dot": V, "features": R}[where][5, 0] = bad
    msg = rf"{where} contains 1 NaN/inf value\(s\) \(first at row 5"
    with pytest.raises(ValueError, match=msg):
        ExtGMM(n_components=2).fit(X, V, features=R)


@pytest.mark.parametrize("cls", [GeoGMM, SEDS])
def test_fewer_samples_than_components(cls):
    X = np.random.default_rng(1).normal(size=(3, 2))
    with pytest.raises(ValueError, match="3 samples for n_components=6.*lower n_components"):
        cls(n_components=6).fit(X, -X)


@pytest.mark.parametrize("cls", [GeoGMM, SEDS])
def test_constant_state_dimension_is_regularised(cls):
    # Planar motion recorded in 3-D: z never changes. reg_covar keeps covariances invertible.
    rng = np.random.default_rng(2)
    X = np.column_stack([rng.normal(size=(150, 2)), np.full(150, 0.4)])
    V = np.column_stack([-X[:, :2], np.zeros(150)])
    m = cls(n_components=2).fit(X, V, **({"target": [0, 0, 0.4]} if cls is SEDS else {}))
    pred = m.predict(X)
    assert np.all(np.isfinite(pred))
    np.testing.assert_allclose(pred[:, 2], 0.0, atol=1e-6)
    assert m.score(X, V) > 0.9


@pytest.mark.parametrize("cls", [ExtGMM, StableExtGMM])
def test_constant_feature_rejected(data, cls):
    X, V, _ = data
    with pytest.raises(ValueError, match="feature 'liquid_height' is constant.*drop the feature"):
        cls(n_components=2).fit(X, V, features=np.full((120, 1), 0.3),
                                feature_names=["liquid_height"])


def test_feature_missing_in_some_demos(data, tmp_path):
    X, V, R = data
    with pytest.raises(ValueError, match="features has 100 rows but X has 120.*missing"):
        ExtGMM(n_components=2).fit(X, V, features=R[:100])
    # As lists of demos: one demo recorded without the feature column.
    Xs, Vs = [X[:60], X[60:]], [V[:60], V[60:]]
    with pytest.raises(ValueError, match="different numbers of columns"):
        ExtGMM(n_components=2).fit(Xs, Vs, features=[R[:60], np.empty((60, 0))])
    with pytest.raises(ValueError, match="needs features=R"):
        ExtGMM(n_components=2).fit(X, V)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text("x_0,liquid_height\n0,0.1\n1,0.2\n")
    b.write_text("x_0\n0\n1\n")
    with pytest.raises(ValueError, match=r"b.csv lacks feature column\(s\) \['liquid_height'\]"):
        load_demos([a, b], features=["liquid_height"])


def test_singular_covariance(data):
    X, V, _ = data
    # Collapsed clusters (repeated samples): regularised by default...
    Xd = np.repeat(X[:3], 20, axis=0)
    assert np.all(np.isfinite(GeoGMM(n_components=3).fit(Xd, -Xd).predict(Xd)))
    # ...and a clear error when the user switched regularisation off.
    with pytest.raises(ValueError, match="singular: raise reg_covar"):
        GeoGMM(n_components=3, reg_covar=0.0).fit(Xd, -Xd)
    with pytest.raises(ValueError, match="not positive definite"):
        GMR(np.ones(1), np.zeros((1, 3)), np.zeros((1, 3, 3)), [0, 1], [2])


def test_shape_mismatches(data):
    X, V, R = data
    with pytest.raises(ValueError, match="X_dot has 100 rows but X has 120"):
        GeoGMM(n_components=2).fit(X, V[:100])
    with pytest.raises(ValueError, match="X_dot has 1 column"):
        GeoGMM(n_components=2).fit(X, V[:, :1])
    m = ExtGMM(n_components=2).fit(X, V, features=R)
    with pytest.raises(ValueError, match="X must have 2 column"):
        m.predict(np.zeros((3, 3)), features=np.zeros((3, 1)))
    with pytest.raises(ValueError, match=r"needs features=R with 1 column\(s\) \(f0\)"):
        m.predict(X)
    with pytest.raises(ValueError, match="not fitted yet"):
        GeoGMM().predict(X)
    with pytest.raises(ValueError, match="objective must be one of"):
        SEDS(objective="mae").fit(X, V)


def test_seds_init_choices(data):
    X, V, _ = data
    with pytest.raises(ValueError, match="init must be one of"):
        SEDS(init="kmeans").fit(X, V)
    with pytest.raises(ValueError, match="too short for n_components=3: use init='em'"):
        SEDS(n_components=3, init="time").fit([X[:5]], [V[:5]])
