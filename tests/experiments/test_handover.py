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
    assert H.run_setting(m["GeoGMM"], slow).outcome == "dropped"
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
