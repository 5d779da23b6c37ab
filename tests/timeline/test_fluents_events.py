"""Fluents and events of a scripted pour whose timings are known (synthetic.py)."""

import math

import numpy as np
import pytest

from taskgames.timeline import Timeline, TimelineConfig, select_segments
from taskgames.timeline.synthetic import scripted_pour

DT = 0.011  # one logging step (100 Hz) plus slack


def close(iv, b, e, tol=DT):
    return abs(iv.begin - b) <= tol and abs(iv.end - e) <= tol


def test_contacts_symmetric_and_grasp_release(pour_tl):
    c = pour_tl.holds_tt("contacts", "mug", "hand")
    assert c == pour_tl.holds_tt("contacts", "hand", "mug")
    assert len(c) == 1 and close(c[0], 1.0, 6.5)
    held = pour_tl.holds_tt("held", "hand", "mug")
    assert len(held) == 1 and close(held[0], 1.0, 6.5)
    assert pour_tl.holds_tt("grasp", "hand", "mug").to_list() == [[1.0, 1.0]]
    assert pour_tl.holds_tt("release", "hand", "mug").to_list() == [[6.5, 6.5]]


def test_tilted_above_on(pour_tl):
    tilt = pour_tl.holds_tt("tilted", "mug", angle=math.pi / 6)
    assert len(tilt) == 1 and close(tilt[0], 3.0, 5.0)
    assert len(pour_tl.holds_tt("tilted", "mug", angle=math.radians(70))) == 0
    above = pour_tl.holds_tt("above", "mug", "pancake_maker")
    assert len(above) == 1 and above[0].begin < 2.5 and above[0].end > 5.5
    # on = contacts ∧ above: the mug stands on the table before the lift and after putting down.
    on = pour_tl.holds_tt("on", "mug", "table")
    assert len(on) == 2 and close(on[0], 0.0, 1.05) and close(on[1], 6.5, 8.0)
    assert len(pour_tl.holds_tt("on", "mug", "pancake_maker")) == 0
    assert pour_tl.holds("held", "hand", "mug", t=3.0)
    assert not pour_tl.holds("held", "hand", "mug", t=0.5)


def test_in_particles_and_sets(pour_tl):
    p0 = pour_tl.holds_tt("in", "particle_000", "mug")
    assert len(p0) == 1 and close(p0[0], 0.0, 3.2)
    on_maker = pour_tl.holds_tt("in", "particle_000", "pancake_maker")
    assert on_maker[-1].end == 8.0 and 3.2 < on_maker[0].begin <= 3.5 + DT
    stays = pour_tl.holds_tt("in", "particle_019", "mug")
    assert stays.to_list() == [[0.0, 8.0]]
    # A set holds while all members are in: until the first of them leaves.
    both = pour_tl.holds_tt("in", ["particle_000", "particle_019"], "mug")
    assert len(both) == 1 and close(both[0], 0.0, 3.2)
    mix = pour_tl.holds_tt("in", "mix", "mug")
    assert len(mix) == 1 and close(mix[0], 0.0, 3.2)
    spilled = pour_tl.holds_tt("in", "particle_016", "table")
    assert spilled[-1].end == 8.0


def test_pour_and_spill_events(pour_tl):
    pour = pour_tl.holds_tt("pour", "mug", "pancake_maker")
    # First particle out at 3.2, last poured one (k=15) leaves 3.95, lands by 4.25.
    assert len(pour) == 1 and close(pour[0], 3.2, 4.25, tol=0.15)
    spill = pour_tl.holds_tt("spill", "mug", "table")
    assert len(spill) == 1 and close(spill[0], 4.0, 4.4, tol=0.1)
    assert set(k[0] for k in pour_tl.events) == {"grasp", "release", "pour", "spill"}


def test_no_tilt_no_pour_event():
    tl = Timeline.from_episode(scripted_pour(tilt_deg=0.0))
    assert len(tl.holds_tt("pour", "mug", "pancake_maker")) == 0
    # The particles still move (teleported by the script): in() sees them arrive.
    assert len(tl.holds_tt("in", "particle_000", "pancake_maker")) == 1


def test_moving(pour_tl):
    mv = pour_tl.holds_tt("moving", "mug")
    assert mv[0].begin == pytest.approx(1.0, abs=DT) and not mv.contains(0.5)
    assert not mv.contains(4.0)  # held still, tilted at 60°


def test_simulator_values_sample_and_hold(pour_tl):
    p = pour_tl.simulator_value("position", "mug", 4.0)
    assert np.allclose(p, [0.0, 0.05, 0.9], atol=1e-6)
    rows = pour_tl.simulator_value_tt("data", "mug", (3.0, 5.0))
    # On change: no rows while the mug is held still at 60° (3.5 .. 4.5 s).
    t = rows[:, 0]
    assert t[0] == pytest.approx(3.0) and t[-1] == pytest.approx(4.99)
    assert not np.any((t > 3.5 + DT) & (t < 4.5))
    # The row at 5.00 belongs to the next state; a state holding at the begin comes first.
    later = pour_tl.simulator_value_tt("data", "mug", (4.0, 4.6))
    assert later[0, 0] < 4.0 and np.allclose(later[0, 1:4], [0.0, 0.05, 0.9], atol=1e-6)
    data = pour_tl.simulator_value_tt("data", "mug", (3.0, 3.05))
    assert data.shape == (5, 20) and data[0, 0] == pytest.approx(3.0)
    with pytest.raises(ValueError, match="unknown function"):
        pour_tl.simulator_value_tt("colour", "mug", (0, 1))
    with pytest.raises(KeyError, match="no object 'spoon'"):
        pour_tl.simulator_value("position", "spoon", 1.0)


def test_select_segments_iv_a(pour_tl):
    segs = select_segments(pour_tl, ("tilted", "mug", math.pi / 6),
                           ("above", "mug", "pancake_maker"), obj="mug")
    assert len(segs) == 1
    iv, data = segs[0]
    assert close(iv, 3.0, 5.0) and data.shape[1] == 20


def test_merge_gap_config_changes_result(pour):
    fine = Timeline.from_episode(pour, config=TimelineConfig(contact_merge_gap=0.0))
    coarse = Timeline.from_episode(pour, config=TimelineConfig(contact_merge_gap=10.0))
    assert len(fine.holds_tt("contacts", "mug", "table")) == 2
    assert len(coarse.holds_tt("contacts", "mug", "table")) == 1


def test_config_rejects_negative():
    with pytest.raises(ValueError, match="above_tol must be a number >= 0"):
        TimelineConfig(above_tol=-1)


def test_meta_without_objects_is_a_clear_error(pour):
    meta = {k: v for k, v in pour.meta.items() if k != "objects"}
    with pytest.raises(ValueError, match="meta has no 'objects'"):
        Timeline(meta, pour.world, pour.contacts)
