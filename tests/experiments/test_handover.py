"""Handover with real learned models: ExtGMM waits for the pull and ignores pushes on the way."""

import numpy as np
import pytest

from taskgames.experiments import handover as H


@pytest.fixture(scope="module")
def models():
    demos = H.record_demos(seed=0)
    return demos, H.fit_models(demos, seed=0)


def _setting(*, delay, pushes=()):
    return H.RunSetting(object_index=0, start_index=1, hand_index=0, delay=delay,
                        pushes=tuple(pushes), perception_error=(0.0, 0.0, 0.0))


def test_teacher_opens_only_when_pulled(models):
    demos, _ = models
    assert len(demos) == 5
    for d in demos:
        opening = np.flatnonzero(d.X_dot[:, 3] > 0.005)
        assert len(opening) > 0
        first = opening[0]
        assert np.linalg.norm(d.X[first, :3]) < 0.03  # at the hand
        assert d.R[first, 0] > 1.0  # while pulled


def test_slow_person_geogmm_drops_extgmm_waits(models):
    _, m = models
    slow = _setting(delay=2.3)
    # GeoGMM does not wait for the pull. Its failure was "dropped" before the noslip solver and
    # is classified "forces" with it (classify: let go more than FAR from the hand, or not at all
    # although pulled); either way it fails where ExtGMM succeeds.
    assert H.run_setting(m["GeoGMM"], slow).outcome in ("dropped", "forces")
    assert H.run_setting(m["ExtGMM"], slow).outcome == "success"


def test_push_on_the_way_thgmm_lets_go_extgmm_does_not(models):
    _, m = models
    pushed = _setting(delay=0.8, pushes=[H.Push(start=0.8, duration=0.25,
                                                force=(0.0, 0.0, -16.0))])
    assert H.run_setting(m["ThGMM"], pushed).outcome == "forces"
    assert H.run_setting(m["ExtGMM"], pushed).outcome == "success"


def test_settings_are_reproducible_and_distinct():
    a = H.draw_settings(np.random.default_rng(3), 25)
    b = H.draw_settings(np.random.default_rng(3), 25)
    assert a == b
    assert len({(s.object_index, s.start_index, s.hand_index) for s in a}) == 25


def test_more_runs_than_combinations_repeat_them_and_keep_the_first_runs():
    a = H.draw_settings(np.random.default_rng(3), 25)
    b = H.draw_settings(np.random.default_rng(3), 60)
    assert b[:25] == a and len(b) == 60
    assert len({(s.object_index, s.start_index, s.hand_index) for s in b[:40]}) == 40
    assert len({(s.object_index, s.start_index, s.hand_index) for s in b[40:]}) == 20


def test_wilson_interval():
    lo, hi = H.wilson_interval(45, 50)
    assert lo < 0.9 < hi and 0.77 < lo < 0.80 and 0.95 < hi < 0.97
    assert H.wilson_interval(0, 10)[0] == pytest.approx(0.0, abs=1e-12)


class _Hold:
    """Keep the TCP and the grip where they are."""

    def velocity(self, x, rho=None):
        return np.zeros(4)


def test_a_pushed_object_does_not_creep_out_of_a_closed_grip():
    """The cause of 2 of ExtGMM's 6 failures in 25 runs: after a push had shifted the object in
    the fingers, soft contacts let it creep ~3 mm/s until it was 2 cm off and counted as let go.
    With the noslip solver it stays put for the whole run."""
    push = H.Push(start=0.3, duration=0.3, force=(0.0, 0.0, -18.0))
    task, _ = H._run(_Hold(), H.TEST_OBJECTS[0], start=H.HANDOVER_STARTS[0],
                     hand=H.HAND_TEST[0], delay=5.0, pushes=(push,), duration=4.5)
    tcp = task.data.site_xpos[task.arm.ee_site_id]
    assert task.release_time is None
    assert np.linalg.norm(task.data.xpos[task.obj] - tcp) < 0.75 * H.SLIPPED  # 1.2 cm here


def test_detector_outvotes_a_wrong_first_detection():
    wrong = (0.0, 0.08, 0.0)
    kept = H.HandDetector(wrong, None, rate=0.0)
    assert np.allclose(kept.error(5.0), wrong)  # one detection, kept for the whole run
    det = H.HandDetector(wrong, np.random.default_rng(0), rate=10.0, window=5)
    assert np.allclose(det.error(0.0), wrong)
    later = [np.linalg.norm(det.error(t)) for t in np.arange(0.5, 7.0, 0.1)]
    assert len(det.errors) == 70
    # Looking again 10 times a second, the median of 5 is rarely more than 3 cm off from 0.5 s
    # on: that takes 3 wrong detections among the last 5 (1.4 % of the windows).
    assert np.mean(np.array(later) > 0.03) < 0.1 and np.median(later) < 0.01
    with pytest.raises(ValueError, match="rng"):
        H.HandDetector(wrong, None, rate=10.0)


def test_detection_errors_follow_the_experiment_model():
    rng = np.random.default_rng(1)
    e = np.array([H.draw_detection_error(rng) for _ in range(4000)])
    n = np.linalg.norm(e, axis=1)
    wrong = n > 0.05
    assert abs(wrong.mean() - 0.12) < 0.015
    assert n[wrong].min() >= 0.06 and n[wrong].max() <= 0.09
    assert np.allclose(e[wrong, 0], 0.0)


def test_settings_keep_their_draws_and_seed_each_runs_detector():
    a = H.draw_settings(np.random.default_rng(3), 25)
    b = H.draw_settings(np.random.default_rng(3), 60)
    assert [s.detector_seed for s in a] == [s.detector_seed for s in b[:25]]
    assert len({s.detector_seed for s in b}) == 60


def test_wrong_detection_extgmm_recovers_when_the_detector_looks_again(models):
    """The cause of ExtGMM's geometry failures: it trusted one wrong detection for the whole run
    and brought the object 8 cm from the hand, out of the person's reach."""
    _, m = models
    wrong = H.RunSetting(object_index=0, start_index=1, hand_index=0, delay=0.8, pushes=(),
                         perception_error=(0.0, 0.0, 0.08), detector_seed=5)
    assert H.run_setting(m["ExtGMM"], wrong, detect_rate=0.0).outcome == "geometry"
    assert H.run_setting(m["ExtGMM"], wrong).outcome == "success"
