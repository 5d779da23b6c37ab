"""The reference SEDS of benchmarks/seds_reference.py (published parameterisation, SLSQP with
autodiff): feasible and stable where it stops, and as accurate as a SEDS should be on Line."""

import importlib.util
from pathlib import Path

import numpy as np

from taskgames.experiments import lasa

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "seds_reference.py"


def _module():
    spec = importlib.util.spec_from_file_location("seds_reference", _PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_reference_seds_is_stable_and_fits_line():
    ref = _module()
    demos = lasa.load_shape("Line")
    X, V = lasa.training_data(demos, lasa.Protocol(subsample=20))
    m = ref.ReferenceSEDS(n_components=3, max_iter=40).fit(X, V)
    # SLSQP meets the margin −2ε only to its tolerance, but A_k + A_kᵀ stays negative definite.
    assert m.max_eigenvalue() < 0
    pri = m.theta_[:3]
    assert np.all(pri >= -1e-9) and abs(pri.sum() - 1) < 1e-6
    np.testing.assert_allclose(m.predict(m.target_[None]), 0.0, atol=1e-9)
    ev = lasa.evaluate(m, demos)
    assert ev["vrmse"] < 15 and ev["reach_10h"] < 1.0


def test_fit_both_times_ours_and_the_reference_on_the_same_data():
    ref = _module()
    row = ref.fit_both("Line", lasa.Protocol(n_components=2, subsample=40, max_iter=30),
                       max_iter=20)
    assert row["ours_cpu_s"] > 0 and row["ref_cpu_s"] > 0 and row["ref_iter"] <= 20
    # Ours is stable for every iterate; SLSQP's iterates may leave the feasible set before it
    # converges, so the reference's eigenvalue is only reported (docs/learning.md).
    assert row["ours_max_eig"] < 0 and np.isfinite(row["ref_max_eig"])
    assert {"ours_vrmse", "ref_vrmse", "ours_sea", "ref_sea"} <= set(row)
