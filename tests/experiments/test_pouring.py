"""Pouring with real learned models: ExtGMM stops at the goal height from a partly filled cup,
GeoGMM pours the demonstrated amount again and overflows.

Physics of ~400 particles for five pours: the slowest test of the robot layer (about a minute
of CPU).
"""

import numpy as np
import pytest

from taskgames.experiments import pouring
from taskgames.players.teachers import PouringTeacher
from taskgames.sim.scenes import pouring_scene


@pytest.fixture(scope="module")
def models():
    demos = pouring.record_demos()
    return demos, pouring.fit_models(demos)


def test_scene_starts_with_the_requested_fill():
    scene = pouring_scene(initial_fill=0.4, source_particles=10)
    assert scene.extras["height"].read(scene.data) == pytest.approx(0.4, abs=0.01)
    with pytest.raises(ValueError, match="initial_fill"):
        pouring_scene(initial_fill=1.5)


def test_teacher_reacts_to_the_height():
    t = PouringTeacher(goal=0.8, lead=0.2)
    assert t.velocity(np.array([0.0, 1.0]), np.array([0.3]))[1] > 0  # keep tilting
    assert t.velocity(np.array([0.0, 1.0]), np.array([0.7]))[1] < 0  # enough: tilt back
    with pytest.raises(ValueError, match="goal"):
        PouringTeacher(goal=1.2)


def test_teacher_counts_what_will_still_arrive():
    t = PouringTeacher(goal=0.8, carry=pouring.CARRY)
    x = np.array([0.0, 1.4])
    assert t.velocity(x, np.array([0.5, 0.5, 0.04]))[1] > 0  # 0.5 + 0.29 < 0.8: keep pouring
    assert t.velocity(x, np.array([0.5, 0.5, 0.1]))[1] < 0  # the stream brings 0.09 more
    t.reset()
    assert t.velocity(x, np.array([0.5, 0.5, 0.04]))[1] > 0
    assert t.velocity(x, np.array([0.5, 1.2, 0.04]))[1] < 0  # a full source tips more over
    with pytest.raises(ValueError, match="stream"):
        t.velocity(x, np.array([0.5]))
    with pytest.raises(ValueError, match="carry"):
        PouringTeacher(carry=(0.1, 0.2))


@pytest.mark.slow
@pytest.mark.parametrize(("source", "initial"), [(140, 0.0), (150, 0.0), (160, 0.3), (150, 0.1),
                                                 (150, 0.4)])
def test_teacher_ends_near_80_percent_from_every_start(source, initial):
    """With the old fixed lead the teacher ended at 76.5-90.7 % (90.7 % from 40 %: more was
    left in the source to tip over on the return); counting what will still arrive, at
    76.5-82.5 % (seed 0)."""
    teacher = PouringTeacher(goal=pouring.GOAL, carry=pouring.CARRY)
    r = pouring.run_pour(teacher, initial=initial, source_particles=source, teacher_view=True)
    assert abs(r.final - pouring.GOAL) <= 0.045, r.final
    assert not r.overflow and r.spilled <= 2


@pytest.mark.slow
def test_demos_fill_to_about_80_percent(models):
    demos, _ = models
    finals = [float(d.R[-1, 0]) for d in demos]
    assert all(0.7 <= f <= 0.95 for f in finals), finals


@pytest.mark.slow
def test_from_40_percent_extgmm_reaches_goal_geogmm_overflows(models):
    _, (ext, geo) = models
    r_ext = pouring.run_pour(ext, initial=0.4)
    r_geo = pouring.run_pour(geo, initial=0.4)
    assert abs(r_ext.final - pouring.GOAL) < 0.12
    assert not r_ext.overflow
    assert r_geo.final > r_ext.final + 0.15
    assert r_geo.overflow
