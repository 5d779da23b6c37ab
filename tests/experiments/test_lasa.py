"""LASA benchmark on one real shape (short protocol) and the metrics on known geometry."""

import dataclasses

import numpy as np
import pytest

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
    with pytest.raises(ValueError, match="unknown LASA shape 'Circle'"):
        lasa.load_shape("Circle")


def test_the_target_is_the_demos_end_point_when_aligned_at_the_end():
    """docs/learning.md: with align="end" the training samples are counted back from each demo's
    last sample, so ξ* (the mean of the training demos' last samples) is LASA's end point (0, 0);
    the previous protocol (align="start") ends at sample 995, 0.02-0.18 mm off it."""
    from taskgames.learn import SEDS

    offsets = []
    for name in lasa.SHAPES:
        demos = lasa.load_shape(name)
        assert all(np.array_equal(d.pos[-1], [0.0, 0.0]) for d in demos)
        X, _ = lasa.training_data(demos, lasa.PROTOCOLS["previous"])
        offsets.append(float(np.linalg.norm(np.mean([x[-1] for x in X], axis=0))))
    assert 0.015 < min(offsets) and max(offsets) < 0.185, (min(offsets), max(offsets))
    demos = lasa.load_shape("Angle")
    X, V = lasa.training_data(demos, lasa.Protocol())
    for x, d in zip(X, demos, strict=True):
        assert np.array_equal(x[-1], d.pos[-1]) and len(x) == 200
    m = SEDS(n_components=2, max_iter=5).fit(X, V)
    np.testing.assert_allclose(m.target_, [0.0, 0.0], atol=1e-12)
    with pytest.raises(ValueError, match="align must be"):
        lasa.training_data(demos, lasa.Protocol(align="middle"))


def test_reach_rings_and_batched_rollout():
    from taskgames.learn import SEDS

    demos = lasa.load_shape("Line")
    X, V = lasa.training_data(demos, lasa.Protocol(subsample=10))
    m = SEDS(n_components=2, max_iter=40, lyapunov_metric="learned").fit(X, V)
    starts = lasa.ring_starts(demos, m.target_)
    assert starts.shape == (48, 2)
    r = np.linalg.norm(starts - m.target_, axis=1)
    far = max(np.linalg.norm(d.pos - m.target_, axis=1).max() for d in demos)
    np.testing.assert_allclose(np.unique(r.round(6)), far * np.array(lasa.RING_RADII),
                               rtol=1e-6)
    batch = lasa.batch_rollout(m, starts[:3], dt=0.01, n_steps=50)
    for j in range(3):
        np.testing.assert_allclose(batch[:, j], m.rollout(starts[j], dt=0.01, n_steps=50),
                                   rtol=1e-9, atol=1e-9)
    ev = lasa.evaluate(m, demos)
    assert ev["reach_10h"] <= ev["reach_h"] + 1e-9  # a stable system only gets closer
    assert ev["reached_10h"] == (ev["reach_10h"] < 1.0)
    rings = lasa.evaluate_rings(m, demos, m.target_)
    assert rings["ood_starts"] == 48 and 0.0 <= rings["ood_reached"] <= 1.0


def test_bench_lasa_protocol_choice_and_figure(tmp_path):
    from typer.testing import CliRunner

    from taskgames.cli import app

    bad = CliRunner().invoke(app, ["bench", "lasa", "--protocol", "fast", "--shapes", "Line"])
    assert bad.exit_code == 2 and "choose one of default, reference" in bad.output
    fig = tmp_path / "lasa.png"
    ok = CliRunner().invoke(app, ["bench", "lasa", "--shapes", "Line", "--max-iter", "20",
                                  "--subsample", "20", "--rings", "--json", "--figure", str(fig)])
    assert ok.exit_code == 0, ok.output
    import json

    res = json.loads(ok.output)
    assert res["protocol"]["lyapunov_metric"] == "learned" and res["protocol"]["max_iter"] == 20
    row = res["shapes"][0]
    assert {"reach_h", "reach_10h", "reached_h", "ood_reached", "train_cpu_s"} <= set(row)
    assert fig.stat().st_size > 10_000


def test_the_velocity_rmse_is_the_norm_and_the_coordinate_one_is_it_over_sqrt2():
    r = lasa.run_shape("Line", lasa.Protocol(subsample=10, max_iter=20))
    assert np.isclose(r["vrmse"], np.sqrt(2) * r["vrmse_coord"])


def test_the_fastest_demos_arrive_late_with_a_symmetric_error_and_in_time_with_slow_weight():
    """docs/learning.md "Why reproductions arrived late": the 7 CShape demos follow one path in
    2.99-4.70 s. Fitting their mean speed (κ = 1) leaves exactly the reproductions of the two
    shortest demos short of the target at their own horizon; the default κ brings the worst one
    within 1 mm, still provably stable."""
    demos = lasa.load_shape("CShape")
    short = lasa.Protocol(subsample=10, max_iter=100)
    sym = lasa.run_shape("CShape", dataclasses.replace(short, slow_weight=1.0), keep_model=True)
    m = sym["model_"]
    durations = np.array([d.t[-1] - d.t[0] for d in demos])
    dist = np.array([np.linalg.norm(m.rollout(d.pos[0], dt=float(np.diff(d.t).mean()),
                                              n_steps=len(d.pos) - 1)[-1] - d.pos[-1])
                     for d in demos])
    assert set(np.flatnonzero(dist > 1.0)) == set(np.argsort(durations)[:2]), (durations, dist)
    assert lasa.PROTOCOLS["default"].slow_weight > 1.0
    fast = lasa.run_shape("CShape", short)
    assert fast["reach_h"] < 1.0 < sym["reach_h"]
    assert fast["max_eig"] < 0
    # The price is small: the velocity RMSE rises by less than 10 %.
    assert fast["vrmse"] < 1.1 * sym["vrmse"]
