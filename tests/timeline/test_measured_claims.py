"""The accuracy the docs state, measured against ground truth: one kitchen trial recorded twice,
with the kitchen's tolerances (what `collect` stores) and with every tolerance 0 (every state
at every 1 ms step; the monitors never change the simulation, so it is the same trial).

docs/episodes.md: a held orientation is within 4·asin(0.01) = 2.29° and a position within 1.5 mm
of the truth. docs/timelines.md: in() interval ends within ~21 ms of the every-step ones, of
which the 5 ms test grid accounts for less than 5 ms (benchmarks/in_accuracy.py measures more
trials).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from taskgames.games import get_game
from taskgames.record.collect import KITCHEN_TOLERANCES
from taskgames.record.runner import record_trial
from taskgames.timeline import TimelineConfig, build_timeline

GAME, SEED = "pour-no-spill", 0


@pytest.fixture(scope="module")
def recorded():
    g = get_game(GAME)
    trial = g.trials(seed=SEED, n_trials=1)[0]
    stored = record_trial(g, trial, session_seed=SEED, tolerances=KITCHEN_TOLERANCES)
    truth = record_trial(g, trial, session_seed=SEED,
                         tolerances={k: 0.0 for k in KITCHEN_TOLERANCES})
    return stored, truth


def _states(ep, name):
    w = ep.world
    m = np.array(w.column("obj").to_pylist()) == name
    t = w.column("time").to_numpy()[m]
    q = np.column_stack([w.column(f"quat_{c}").to_numpy()[m] for c in "wxyz"]).astype(float)
    p = np.column_stack([w.column(f"pos_{c}").to_numpy()[m] for c in "xyz"]).astype(float)
    o = np.argsort(t, kind="stable")
    return t[o], q[o] / np.linalg.norm(q[o], axis=1, keepdims=True), p[o]


@pytest.mark.parametrize("name", ["mug", "hand", "particle_000"])
def test_held_orientation_and_position_are_within_the_stated_bounds(recorded, name):
    stored, truth = recorded
    tt, qt, pt = _states(truth, name)
    ts, qs, ps = _states(stored, name)
    i = np.searchsorted(ts, tt, side="right") - 1  # sample and hold, at every step
    angle = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(qs[i] * qt, axis=1)), 0, 1)))
    bound = math.degrees(4 * math.asin(KITCHEN_TOLERANCES["quat"]))
    assert bound == pytest.approx(2.29, abs=0.005)
    assert 0.5 < angle.max() <= bound, angle.max()
    assert np.abs(ps[i] - pt).max() <= KITCHEN_TOLERANCES["pos"] * (1 + 1e-6)


def _in_ends(stored, truth, in_resolution: float) -> np.ndarray:
    def timeline(ep, res):
        return build_timeline(meta=ep.meta, world=ep.world, contacts=ep.contacts,
                              inputs=ep.inputs, config=TimelineConfig(in_resolution=res))

    exact, got = timeline(truth, 0.0), timeline(stored, in_resolution)
    errs = []
    for key, iv in exact.fluents.items():
        if key[0] == "in" and key[1].startswith("particle"):
            mine = got.fluents[key]
            assert len(mine) == len(iv), (key, iv, mine)
            errs += [max(abs(a.begin - b.begin), abs(a.end - b.end))
                     for a, b in zip(iv, mine, strict=True)]
    return np.array(errs)


def test_in_interval_ends_against_every_step_truth(recorded):
    stored, truth = recorded
    res = TimelineConfig().in_resolution
    grid_only = _in_ends(truth, truth, res)  # every-step data, tested every 5 ms
    assert grid_only.size > 50 and grid_only.max() < res
    both = _in_ends(stored, truth, res)  # what `query` sees
    assert both.max() <= 0.022 and np.median(both) <= 0.005, (both.max(), np.median(both))
    assert both.max() > res  # the 5 ms the docs once promised is not what holds
