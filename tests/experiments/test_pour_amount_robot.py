"""From game demonstrations to a robot that pours the right amount (issue 8).

A handful of real pour-amount episodes (scripted player, mug at fill levels 1..3) are
recorded into a real store; the Prolog selection, the demonstrations, the models and two robot
pours are checked on them.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from taskgames.experiments import game_demos as gd
from taskgames.experiments.pour_amount_robot import PourAmountTask, pour_once
from taskgames.games.base import Trial
from taskgames.record.collect import _play_one
from taskgames.record.store import EpisodeStore
from taskgames.sim.kitchen_robot import kitchen_robot_scene


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = tmp_path_factory.mktemp("pa") / "episodes"
    EpisodeStore.create(path)
    trials = [Trial(index=i, condition={"viscosity": 4, "container": "mug", "fill_level": lv})
              for i, lv in enumerate((1, 2, 3))]
    n = len(trials)
    with ProcessPoolExecutor(max_workers=2) as pool:
        list(pool.map(_play_one, ["pour-amount"] * n, [{}] * n, trials, ["scripted"] * n,
                      [0] * n, [str(path)] * n))
    return path


@pytest.fixture(scope="module")
def selected(store):
    kb, segments = gd.select_segments(store)
    demos = [gd.demo_from_timeline(kb.timelines[e], c, iv) for e, (c, iv) in
             sorted(segments.items())]
    return kb, segments, demos


@pytest.fixture(scope="module")
def models(selected):
    return gd.fit_game_models(selected[2])


def test_query_selects_the_tilted_part_above_the_maker(selected):
    kb, segments, _ = selected
    assert len(segments) == 3
    for eid, (c, (b, e)) in segments.items():
        tl = kb.timelines[eid]
        assert c == "mug"
        # Inside held ∩ above, and the tilt crosses 5° at both ends (within the 0.6° log
        # tolerance): the segment is exactly the tilted part of the carry over the maker.
        for t in np.linspace(b, e, 7)[1:-1]:
            assert tl.holds("held", "hand", c, t=t)
            assert tl.holds("above", c, "pancake_maker", t=t)
        tilt = tl.tilt_at(c, (b, e))
        assert math.degrees(tilt.max()) > 60
        assert abs(math.degrees(tilt[0]) - 5) < 2
        # Before the segment the mug is upright, so nothing can have been poured yet.
        assert not tl.holds("tilted", c, t=b - 0.05, angle=gd.SEGMENT_TILT)


def test_rho_rises_monotonically_to_what_was_poured(selected):
    kb, _, demos = selected
    for d in demos:
        rho = d.features(("poured",))[:, 0]
        assert rho[0] == 0.0
        assert np.all(np.diff(rho) >= 0)
        assert rho[-1] > 0.5
        # What left the container ends on the maker (or the table): the counts agree.
        score = kb.timelines[d.episode_id].meta["score"]
        assert abs(d.poured[-1] - (score["on_maker"] + score["spilled"])) <= 2
        assert d.on_maker[-1] <= d.poured[-1]
        rate = d.features(("poured", "rate"))[:, 1]
        assert rate.max() > 0 and np.all(rate >= 0)


def test_models_round_trip_and_bad_input(models, tmp_path):
    gd.save_models(models, tmp_path)
    back = gd.load_models(tmp_path)
    x = models.start_state("mug")
    rho = np.array([0.3, 1.0])
    assert np.allclose(back.ext["mug"].velocity(x, rho), models.ext["mug"].velocity(x, rho))
    assert np.allclose(back.start_state("mug"), x)
    assert (tmp_path / "demos.npz").is_file()
    with pytest.raises(ValueError, match="features must start with 'poured'"):
        gd.check_features(("rate",))
    with pytest.raises(ValueError, match="container must be one of"):
        kitchen_robot_scene(container="teapot")


def test_sensor_counts_what_left_the_container():
    scene = kitchen_robot_scene(container="mug", n_particles=20, start=(0.0, -0.05, 0.2))
    task = PourAmountTask(scene, target=20)
    assert task.features(0.0).tolist() == [0.0, 0.0]
    with pytest.raises(ValueError, match="sensor must be"):
        PourAmountTask(scene, target=20, sensor="eyes")


def test_extgmm_stops_near_the_target_where_geogmm_misses(models):
    kw = dict(container="mug", fill_level=2, target=20, start=models.start_state("mug"),
              bounds=models.bounds["mug"], features=models.features)
    ext = pour_once(models.ext["mug"], "ExtGMM", **kw)
    geo = pour_once(models.geo["mug"], "GeoGMM", max_duration=5.0, **kw)
    assert ext.ended == "tilted back"
    assert abs(ext.poured - 20) <= 5, ext
    assert abs(geo.poured - 20) > 5, geo
    # ExtGMM turned back because of ρ: at its steepest tilt ρ had only begun to rise, and the
    # tilt fell while ρ went on to the target.
    peak = int(np.argmax(ext.theta))
    assert ext.rho[peak] < 0.7 <= ext.rho[-1]
    assert ext.theta[-1] < ext.theta[peak] - math.radians(60)
