"""Demo files: CSV and NPZ columns, per-demo differentiation."""

import numpy as np

from taskgames.learn import ExtGMM, load_demos


def test_csv_with_demo_ids_and_no_velocities_is_differentiated(tmp_path):
    t = np.linspace(0, 1, 11)
    rows = ["demo,t,x_a,x_b,liquid_height"]
    for d in (0, 1):
        for ti in t:
            rows.append(f"{d},{ti},{2 * ti + d},{ti**2},{0.1 * ti}")
    p = tmp_path / "demos.csv"
    p.write_text("\n".join(rows) + "\n")
    demos = load_demos([p], features=["liquid_height"])
    assert len(demos) == 2
    d = demos[1]
    assert d.X.shape == (11, 2) and d.features.shape == (11, 1)
    assert d.names == ("liquid_height",) and d.state_names == ("a", "b")
    np.testing.assert_allclose(d.X_dot[:, 0], 2.0)
    np.testing.assert_allclose(d.X_dot[1:-1, 1], 2 * t[1:-1])  # central differences are exact


def test_npz_with_velocities_feeds_a_model(tmp_path):
    rng = np.random.default_rng(0)
    x = rng.normal(size=(80, 2))
    rho = rng.uniform(size=80)
    p = tmp_path / "d.npz"
    np.savez(p, x_0=x[:, 0], x_1=x[:, 1], xdot_0=-x[:, 0] * rho, xdot_1=-x[:, 1] * rho, rho=rho)
    (demo,) = load_demos([p], features=["rho"])
    np.testing.assert_array_equal(demo.X_dot[:, 0], -x[:, 0] * rho)
    m = ExtGMM(n_components=2).fit([demo.X], [demo.X_dot], features=[demo.features],
                                   feature_names=demo.names)
    assert m.score(demo.X, demo.X_dot, features=demo.features) > 0.5
