"""Where is the robot weak (issue 16): the scoring of situations and the proposals it makes.

The mixtures here are fitted for real (ExtGMM, EM) on synthetic pours shaped like the players':
tilt up, pour at a steady stream until the target of 20 has left, tilt back.
"""

from __future__ import annotations

import numpy as np
import pytest

from taskgames.experiments.active import proposals as pr
from taskgames.experiments.active import scoring as sc
from taskgames.experiments.game_demos import GameDemo, fit_game_models
from taskgames.games.pour_amount import FILL_LEVELS


def _pour(container: str, fill_level: int, target: int, rng) -> GameDemo:
    n = FILL_LEVELS[fill_level]
    stream = 20.0 + rng.normal(0, 1.0)  # particles/s
    t_up, t_pour = 1.0, min(target, n) / stream
    t = np.arange(0, t_up + t_pour + 0.6, 0.02)
    theta = np.interp(t, [0, t_up, t_up + t_pour, t[-1]], [0.1, 1.7, 1.9, 0.1])
    y = -0.02 * np.sin(theta) + rng.normal(0, 1e-4, t.size)
    z = 0.01 * (1 - np.cos(theta)) + rng.normal(0, 1e-4, t.size)
    X = np.column_stack([y, z, theta])
    poured = np.clip((t - t_up) * stream, 0, min(target, n))
    return GameDemo(episode_id=f"e-{container}-{fill_level}-{rng.integers(1e9)}", player="test",
                    container=container, fill_level=fill_level, n_particles=n, target=target,
                    interval=(0.0, float(t[-1])), t=t, X=X, X_dot=np.gradient(X, t, axis=0),
                    poured=poured, on_maker=poured)


@pytest.fixture(scope="module")
def models():
    rng = np.random.default_rng(0)
    demos = [_pour(c, lv, 20, rng) for c in ("mug", "bottle") for lv in FILL_LEVELS
             for _ in range(2)]
    # The reserve feature: its novelty for a pour that runs short is the case to test.
    return fit_game_models(demos, n_components=6, seed=0, features=("poured", "rate", "reserve"))


def test_novelty_is_low_where_demonstrated_and_high_for_unseen_targets(models):
    nov = sc.Novelty(models)
    seen = [nov(("mug", lv, 20)) for lv in FILL_LEVELS]
    # The reference is the median of the demonstrated conditions: they sit around 0.
    assert np.median(seen) == pytest.approx(0.0, abs=1e-9)
    assert max(abs(v) for v in seen) < 5
    # A target of 10 doubles rate/target; 30 from a mug of 40 runs short of reserve half-way.
    assert nov(("mug", 4, 10)) > max(seen) + 1
    assert nov(("mug", 2, 30)) > nov(("mug", 2, 20)) + 1
    assert nov(("mug", 4, 10)) > nov(("mug", 4, 15)) > np.median(seen)
    # A container without demonstrations is as unfamiliar as can be.
    assert nov(("jug", 2, 20)) == float("inf")


def test_nominal_path_follows_the_feature_definitions():
    R = sc.nominal_features(("mug", 2, 30), rate=15.0, n_points=4,
                            features=("poured", "rate", "reserve", "togo", "flow"))
    # poured/target 0..1; rate/target (0 at the start); reserve = min(1, (40 − poured)/30);
    # togo = min(30 − poured, 10) / 10; flow = rate / 20.
    np.testing.assert_allclose(R[:, 0], [0, 1 / 3, 2 / 3, 1])
    np.testing.assert_allclose(R[:, 1], [0, 0.5, 0.5, 0.5])
    np.testing.assert_allclose(R[:, 2], [1, 1, 2 / 3, 1 / 3])
    np.testing.assert_allclose(R[:, 3], [1, 1, 1, 0])
    np.testing.assert_allclose(R[:, 4], [0, 0.75, 0.75, 0.75])
    # The default's empty: 1 only where the target is all the container holds.
    assert sc.nominal_features(("mug", 1, 20), rate=15.0)[:, 2].tolist() == [1.0] * 21
    assert set(sc.nominal_features(("mug", 2, 30), rate=15.0)[:, 2]) == {0.0}


def test_measured_error_ranks_before_agreement(models):
    keys = [("mug", 4, 20), ("mug", 3, 20), ("mug", 2, 20)]
    errors = {keys[0]: [0.0], keys[1]: [-7.0], keys[2]: [3.0]}
    scores = sc.score_situations(models, keys, errors, novelty_weight=0.0)
    assert [s.key for s in scores] == [keys[1], keys[2], keys[0]]
    by = {s.key: s for s in scores}
    assert by[keys[1]].score == pytest.approx(7 / 3)
    assert by[keys[2]].score == pytest.approx(1.0)  # at the edge of ±3
    assert by[keys[0]].score == 0.0 and by[keys[0]].tried and by[keys[0]].error == 0.0
    # Novelty adds to a tried situation's score only where it is less familiar than the demos.
    far = sc.score_situations(models, [("mug", 4, 10)], {("mug", 4, 10): [0.0]})[0]
    assert far.novelty > 1
    assert far.score == pytest.approx(sc.NOVELTY_WEIGHT * sc.unfamiliarity(far.novelty))
    # Saturated: a measured miss always ranks above a hit, however unfamiliar.
    assert sc.unfamiliarity(-3.0) == 0.0 and sc.unfamiliarity(1e5) == 1.0
    assert sc.unfamiliarity(sc.NOVELTY_CAP / 2) == pytest.approx(0.5)


def test_untried_situations_count_as_misses_until_tried(models):
    scores = sc.score_situations(models, [("mug", 4, 20), ("mug", 4, 10)],
                                 {("mug", 4, 20): [1.0]})
    untried = next(s for s in scores if not s.tried)
    assert untried.key == ("mug", 4, 10) and untried.error is None
    assert untried.score == pytest.approx(1.0 + sc.unfamiliarity(untried.novelty))
    assert scores[0] is untried
    with pytest.raises(ValueError, match="tol must be"):
        sc.score_situations(models, [], tol=0)


def test_pick_active_takes_the_weakest_and_spreads_a_round(models):
    keys = [("mug", 4, 20), ("mug", 3, 20), ("mug", 2, 20), ("bottle", 2, 20)]
    errors = {keys[0]: [0.0], keys[1]: [-18.0], keys[2]: [4.0], keys[3]: [1.0]}
    scores = sc.score_situations(models, keys, errors, novelty_weight=0.0)
    rng = np.random.default_rng(0)
    picked = pr.pick_active(scores, 3, rng=rng)
    # 18/3 = 6, then a quarter of it, 1.5 > 4/3: asked twice; then the miss by 4.
    assert [sc.situation_key(c) for c in picked] == [keys[1], keys[1], keys[2]]
    assert pr.pick_active(scores, 0, rng=rng) == []
    # Two demonstrations per pick: the worst twice, then the next twice, the last pick cut to k.
    two = pr.pick_active(scores, 5, rng=rng, per_situation=2)
    assert [sc.situation_key(c) for c in two] == [keys[1]] * 2 + [keys[1]] * 2 + [keys[2]]
    with pytest.raises(ValueError, match="per_situation must be"):
        pr.pick_active(scores, 2, rng=rng, per_situation=0)


def test_pick_uniform_is_seeded_and_covers_the_space():
    space, _ = pr.condition_space()
    a = pr.pick_uniform(space, 200, rng=np.random.default_rng(3))
    b = pr.pick_uniform(space, 200, rng=np.random.default_rng(3))
    assert a == b
    assert len({sc.situation_key(c) for c in a}) > 0.8 * len(space)


def test_empty_without_a_pour_that_empties_is_refused_clearly():
    """`empty` is constant without fill level 1 (every target 20 < what fill 2..4 hold)."""
    rng = np.random.default_rng(1)
    demos = [_pour("mug", lv, 20, rng) for lv in (2, 3, 4) for _ in range(2)]
    with pytest.raises(ValueError, match="cannot learn from the mug demonstrations: feature "
                                         "'empty' is constant.*record every fill level"):
        fit_game_models(demos, n_components=3, seed=0)
    ok = fit_game_models(demos, n_components=3, seed=0, features=("poured", "rate"))
    assert ok.features == ("poured", "rate") and "mug" in ok.ext


def test_averaged_fits_are_the_mean_of_their_members_regressions():
    """``n_average``: ξ̇ is the mean of M ExtGMMs fitted with disjoint EM seeds; the novelty
    score and the pour cache read the pooled mixture (its density is the members' mean)."""
    from taskgames.experiments.game_models import AveragedExtGMM
    from taskgames.learn.ds import ExtGMM
    from taskgames.learn.gmm import gmm_log_likelihood

    rng = np.random.default_rng(1)
    demos = [_pour(c, lv, 20, rng) for c in ("mug", "bottle") for lv in FILL_LEVELS
             for _ in range(2)]
    single = fit_game_models(demos, n_components=6, seed=1)
    avg = fit_game_models(demos, n_components=6, seed=1, n_average=3)
    assert type(single.ext["mug"]) is ExtGMM
    m = avg.ext["mug"]
    assert isinstance(m, AveragedExtGMM) and len(m.members) == 3
    # Model seed 1 with 3 members uses EM seeds 3, 4, 5: disjoint from seed 0's 0, 1, 2.
    assert [mm.random_state for mm in m.members] == [3, 4, 5]
    assert m.n_components == 6 and m.priors_.shape == (18,)
    assert m.priors_.sum() == pytest.approx(1.0)
    # The members differ (otherwise averaging would be a no-op) ...
    x, rho = np.array([-0.02, 0.005, 1.2]), np.array([0.4, 1.0, 0.0])
    vs = np.array([mm.velocity(x, rho) for mm in m.members])
    assert np.ptp(vs, axis=0).max() > 1e-6
    # ... and the average is their mean, point by point and in batch.
    np.testing.assert_allclose(m.velocity(x, rho), vs.mean(axis=0))
    X = demos[0].X[::10]
    R = demos[0].features(avg.features)[::10]
    np.testing.assert_allclose(m.predict(X, R),
                               np.mean([mm.predict(X, R) for mm in m.members], axis=0))
    # Pooled density = mean of the members' densities (what rho_marginal feeds the novelty).
    Y = np.hstack([X, R, np.zeros_like(X)])
    pooled = np.exp(gmm_log_likelihood(Y, m.priors_, m.means_, m.covariances_))
    each = np.mean([np.exp(gmm_log_likelihood(Y, mm.priors_, mm.means_, mm.covariances_))
                    for mm in m.members], axis=0)
    np.testing.assert_allclose(pooled, each, rtol=1e-9)
    nov = sc.Novelty(avg)
    assert np.isfinite(nov(("mug", 2, 30)))
    # The default is the single fit, unchanged.
    np.testing.assert_array_equal(fit_game_models(demos, n_components=6, seed=1).ext["mug"]
                                  .means_, single.ext["mug"].means_)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="n_average"):
            fit_game_models(demos, n_components=6, n_average=bad)
    with pytest.raises(ValueError, match="at least one"):
        AveragedExtGMM([])


def test_averaged_models_are_saved_and_read_back(tmp_path):
    from taskgames.experiments.game_models import AveragedExtGMM, load_models, save_models

    rng = np.random.default_rng(2)
    demos = [_pour(c, lv, 20, rng) for c in ("mug", "bottle") for lv in FILL_LEVELS]
    avg = fit_game_models(demos, n_components=4, seed=0, n_average=2)
    save_models(avg, tmp_path)
    back = load_models(tmp_path)
    assert isinstance(back.ext["bottle"], AveragedExtGMM) and len(back.ext["bottle"].members) == 2
    x, rho = np.array([-0.02, 0.005, 1.2]), np.array([0.4, 1.0, 0.0])
    np.testing.assert_allclose(back.ext["bottle"].velocity(x, rho),
                               avg.ext["bottle"].velocity(x, rho))
