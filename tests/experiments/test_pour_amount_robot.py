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
from taskgames.experiments import game_samples as gs
from taskgames.experiments.pour_amount_robot import PourAmountTask, pour_once
from taskgames.games import PourAmount
from taskgames.games.base import Trial
from taskgames.record.collect import play_one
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
        list(pool.map(play_one, [PourAmount()] * n, trials, ["scripted"] * n,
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
    # Three demonstrations: fewer components than the default for a whole session.
    return gd.fit_game_models(selected[2], n_components=6)


def test_query_selects_the_tilted_part_above_the_maker(selected):
    kb, segments, _ = selected
    assert len(segments) == 3
    for eid, (c, (b, e)) in segments.items():
        tl = kb.timelines[eid]
        assert c == "mug"
        # Inside held ∩ above, and the tilt crosses 5° at both ends (within the log tolerance,
        # a rotation of at most 2.3°, about 1.6° measured): the segment is exactly the tilted
        # part of the carry over the maker.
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
    rho = np.array([0.3, 1.0, 0.0])
    assert back.features == gd.DEFAULT_FEATURES == ("poured", "rate", "empty")
    assert np.allclose(back.ext["mug"].velocity(x, rho), models.ext["mug"].velocity(x, rho))
    assert np.allclose(back.start_state("mug"), x)
    assert (tmp_path / "demos.npz").is_file()
    with pytest.raises(ValueError, match="features must start with one of"):
        gd.check_features(("rate",))
    with pytest.raises(ValueError, match="at most once"):
        gd.check_features(("poured", "empty", "empty"))
    with pytest.raises(ValueError, match="container must be one of"):
        kitchen_robot_scene(container="teapot")


def test_sensor_counts_what_left_the_container():
    scene = kitchen_robot_scene(container="mug", n_particles=20, start=(0.0, -0.05, 0.2))
    task = PourAmountTask(scene, target=20)
    # poured, rate, empty = 1 when the target is all the mug holds (a player empties it)
    assert task.features(0.0).tolist() == [0.0, 0.0, 1.0]
    assert PourAmountTask(scene, target=15).features(0.0).tolist() == [0.0, 0.0, 0.0]
    # reserve = min(1, what is still in the container / target); togo, flow in particles
    names = ("poured", "reserve", "togo", "flow")
    assert PourAmountTask(scene, target=40, features=names).features(0.0).tolist() == [
        0.0, 0.5, 1.0, 0.0]
    with pytest.raises(ValueError, match="sensor must be"):
        PourAmountTask(scene, target=20, sensor="eyes")


def test_extgmm_stops_near_the_target_where_geogmm_misses(models):
    kw = dict(container="mug", fill_level=2, target=20, start=models.start_state("mug"),
              bounds=models.bounds["mug"], features=models.features)
    ext = pour_once(models.ext["mug"], "ExtGMM", **kw)
    geo = pour_once(models.geo["mug"], "GeoGMM", max_duration=5.0, **kw)
    assert ext.ended in ("tilted back", "came to rest"), ext  # not the time limit
    assert abs(ext.poured - 20) <= 5, ext
    assert abs(geo.poured - 20) > 5, geo
    # ExtGMM turned back because of ρ: at its steepest tilt ρ had only begun to rise, and the
    # tilt fell while ρ went on to the target.
    peak = int(np.argmax(ext.theta))
    assert ext.rho[peak] < 0.7 <= ext.rho[-1]
    assert ext.theta[-1] < ext.theta[peak] - math.radians(60)


def test_training_samples_follow_the_path_and_lead_the_motion():
    t = np.arange(0, 1.0, 0.02)
    theta = np.where(t < 0.5, 0.3 * t, 0.15 - 2.6 * (t - 0.5))  # slow up, fast back
    X = np.column_stack([0.01 * t, 0.02 + 0.0 * t, theta])
    V = np.gradient(X, t, axis=0)
    R = np.column_stack([t, t ** 2])
    Xp, Vp, Rp = gs.along_path(X, V, R)
    # No step between two samples is larger than PATH_STEP, and every original row is kept.
    assert np.all(np.abs(np.diff(Xp, axis=0)) <= gs.PATH_STEP + 1e-12)
    assert all(np.isclose(Xp, row).all(axis=1).any() for row in X)
    assert len(Xp) == len(Vp) == len(Rp) > len(X)
    fast = np.count_nonzero(Vp[:, 2] < 0) / np.count_nonzero(V[:, 2] < 0)
    slow = np.count_nonzero(Vp[:, 2] > 0) / np.count_nonzero(V[:, 2] > 0)
    assert fast > 2 * slow  # the fast tilt-back gains weight
    # Labels lead by 2 samples (40 ms at 50 Hz); the end repeats the last one.
    L = gs.lead_velocity(V, 0.04)
    np.testing.assert_array_equal(L[:-2], V[2:])
    np.testing.assert_array_equal(L[-2:], V[[-1, -1]])
    rel = gs.relative_state(X + [0.3, -0.2, 0.0])
    np.testing.assert_allclose(rel[0, :2], 0.0)
    np.testing.assert_allclose(rel[:, 2], theta)


def test_targets_a_container_cannot_hold_are_left_out_of_the_count():
    from taskgames.experiments.pour_amount_robot import PourAmountResult, PourOutcome

    outs = [PourOutcome(model=m, container="mug", fill_level=lv, target=30, poured=p,
                        spilled=0, left=0, duration=1.0, max_tilt_deg=90.0, ended="tilted back")
            for m, lv, p in (("ExtGMM", 1, 20), ("ExtGMM", 2, 29), ("GeoGMM", 1, 0),
                             ("GeoGMM", 2, 0))]
    res = PourAmountResult(outcomes=outs, models=gd.LearnedModels(), targets=(30,),
                           sensor="left")
    summ = res.within()
    assert summ["ExtGMM"].startswith("1/1 pours within ±3")
    assert "1 with fewer particles than the target left out" in summ["ExtGMM"]
    assert summ["GeoGMM"].startswith("0/1")
    assert res.rows()[0]["fill level"] == "1 (20) < target"


def test_cli_refuses_malformed_targets_with_the_fix(tmp_path):
    from typer.testing import CliRunner

    from taskgames.cli import app

    res = CliRunner().invoke(app, ["experiment", "pour-amount-robot", "--store",
                                   str(tmp_path), "--targets", "20,ten"])
    assert res.exit_code == 2
    assert "--targets must be whole particle counts" in res.output
    assert "'20,ten'" in res.output
