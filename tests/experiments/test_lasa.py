"""LASA benchmark on one real shape (short protocol) and the metrics on known geometry."""

import numpy as np

from taskgames.experiments import lasa


def test_swept_area_and_dtw_on_known_curves():
    t = np.linspace(0, 1, 11)
    a = np.column_stack([t, np.zeros_like(t)])
    b = a + [0.0, 2.0]  # parallel offset: a 1 x 2 rectangle
    assert np.isclose(lasa.swept_error_area(a, b), 2.0)
    assert lasa.swept_error_area(a, a) == 0.0
    assert lasa.dtw_distance(a, a) == 0.0
    assert lasa.dtw_distance(a, b) > 0


def test_one_shape_is_learned_stably_and_reproduced():
    demos = lasa.load_shape("Line")
    assert len(demos) == 7 and demos[0].pos.shape == (1000, 2)
    r = lasa.run_shape("Line", lasa.Protocol(subsample=10, max_iter=60))
    assert r["max_eig"] < 0
    # Line is the easiest shape: millimetre-level errors on a ~40 mm motion.
    assert r["vrmse"] < 15 and r["sea"] < 200 and r["dtw"] < 100
    res = {"shapes": [r], "mean": lasa.summarize([r]), "model": "seds", "protocol": {}}
    assert lasa.table(res).row_count == 2


def test_unknown_shape_is_named():
    import pytest

    with pytest.raises(ValueError, match="unknown LASA shape 'Circle'"):
        lasa.load_shape("Circle")


def test_the_target_is_the_mean_of_the_subsampled_last_samples():
    """docs/learning.md: ξ* is the mean of sample 995 (every 5th of 1000), 0.02-0.18 mm from
    LASA's common end point (0, 0), not the mean end point itself."""
    from taskgames.learn import SEDS

    offsets = []
    for name in lasa.SHAPES:
        demos = lasa.load_shape(name)
        assert all(np.array_equal(d.pos[-1], [0.0, 0.0]) for d in demos)
        last = np.mean([d.pos[::lasa.Protocol().subsample][-1] for d in demos], axis=0)
        offsets.append(float(np.linalg.norm(last)))
    assert 0.015 < min(offsets) and max(offsets) < 0.185, (min(offsets), max(offsets))
    demos = lasa.load_shape("Angle")
    X, V = [d.pos[::5] for d in demos], [d.vel[::5] for d in demos]
    m = SEDS(n_components=2, max_iter=5).fit(X, V)
    assert np.allclose(m.target_, np.mean([x[-1] for x in X], axis=0))
    assert np.allclose(m.target_, np.mean([d.pos[995] for d in demos], axis=0))


def test_the_velocity_rmse_is_the_norm_and_the_coordinate_one_is_it_over_sqrt2():
    r = lasa.run_shape("Line", lasa.Protocol(subsample=10, max_iter=20))
    assert np.isclose(r["vrmse"], np.sqrt(2) * r["vrmse_coord"])
