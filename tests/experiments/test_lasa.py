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
