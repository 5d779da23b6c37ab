"""Every binding mode of holds/holds_tt/simulator_value/occurs, and the interval relations."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from taskgames.timeline import allen_relation
from taskgames.timeline.relations import cooccur


def q(kb, goal, **kw):
    return kb.query(goal, **kw)


def test_unbound_fluent_at_a_time_point(kb):
    fs = {a["F"] for a in q(kb, "holds(F, 4.0, 'ep-a')")}
    assert {"held(hand,mug)", "above(mug,pancake_maker)", "contacts(hand,mug)"} <= fs
    assert "on(mug,table)" not in fs


def test_unbound_object_and_timeline(kb):
    objs = {a["O"] for a in q(kb, "holds_tt(held(hand, O), I, TL)")}
    assert objs == {"mug"}
    tls = q(kb, "holds_tt(contacts(O, mug), I, 'ep-b')", distinct=True)
    assert {"O": "hand", "I": [1.0, 6.5]} in tls


def test_unbound_time_point_gives_interval_begins(kb):
    ts = q(kb, "holds(on(mug, table), T, 'ep-a')")
    assert [a["T"] for a in ts] == [0.0, 6.5]


def test_half_bound_intervals(kb):
    assert q(kb, "holds_tt(held(hand, mug), [2.0, E], 'ep-a')") == [{"E": 6.5}]
    assert q(kb, "holds_tt(held(hand, mug), [B, 2.0], 'ep-a')") == [{"B": 1.0}]
    assert q(kb, "holds_tt(held(hand, mug), [2.0, 3.0], 'ep-a')") == [{}]
    assert q(kb, "holds_tt(held(hand, mug), [0.5, 3.0], 'ep-a')") == []
    assert q(kb, "holds_tt(held(hand, mug), [B, E], 'ep-a')") == [{"B": 1.0, "E": 6.5}]


def test_events_scoped_and_enumerated(kb):
    kinds = {a["E"].split("(")[0] for a in q(kb, "occurs(E, 'ep-a')")}
    assert kinds == {"grasp", "release", "pour", "spill"}
    assert q(kb, "occurs(pour(mug, X), [0, 3.0], 'ep-a')") == []
    assert q(kb, "occurs(grasp(H, O), [0, 2], 'ep-a')") == [{"H": "hand", "O": "mug"}]
    # Unbound scope: bound to the occurrence's interval.
    (a,) = q(kb, "occurs(grasp(hand, mug), I, 'ep-b')")
    assert a["I"] == [1.0, 1.0]
    # Scope without a timeline: every timeline's occurrences inside it.
    tls = {a["TL"] for a in q(kb, "occurs(pour(mug, pancake_maker), TL), "
                                  "occurs(pour(mug, pancake_maker), [3.0, 5.0])")}
    assert tls == {"ep-a", "ep-b"}
    # holds/3 of an event at a time point inside it.
    assert q(kb, "holds(pour(mug, pancake_maker), 3.5, TL)", distinct=True) == [
        {"TL": "ep-a"}, {"TL": "ep-b"}]


def test_tilted_takes_an_expression_and_needs_an_angle(kb):
    assert len(q(kb, "holds_tt(tilted(mug, pi/6), I, TL)")) == 2
    assert q(kb, "holds_tt(tilted(mug, 1.2), I, TL)") == []
    from taskgames.kb import QueryError

    with pytest.raises(QueryError) as e:
        q(kb, "holds_tt(tilted(mug, A), I, TL)")
    assert e.value.kind == "instantiation"


def test_in_with_sets_and_particles(kb):
    a = q(kb, "holds_tt(in([particle_000, particle_019], mug), I, 'ep-a')")
    assert len(a) == 1 and a[0]["I"][0] == 0.0 and a[0]["I"][1] == pytest.approx(3.2)
    where = {x["C"] for x in q(kb, "holds_tt(in(particle_000, C), I, 'ep-a')")}
    assert where == {"mug", "pancake_maker"}
    assert q(kb, "hasType(mix, T), partOf(particle_003, mix)") == [{"T": "liquid"}]
    assert q(kb, "subsetOf([particle_001], [particle_000, particle_001])") == [{}]
    assert q(kb, "subsetOf([particle_002], [particle_000, particle_001])") == []


def test_simulator_value_modes(kb):
    (a,) = q(kb, "simulator_value(position(mug, P), 4.0, 'ep-a')")
    assert a["P"] == pytest.approx([0.0, 0.05, 0.9], abs=1e-6)
    states = q(kb, "simulator_value(position(table, P), T, 'ep-a')")
    assert [s["T"] for s in states] == [0.0, 8.0]  # static: first and last state only
    funcs = {a["F"].split("(")[0] for a in q(kb, "simulator_value(F, 0.0, 'ep-a')")}
    assert funcs == {"position", "orientation", "lin_vel", "ang_vel", "bbox", "data"}
    (w,) = q(kb, "simulator_value_tt(position(mug, Ps), [6.9, _], 'ep-a')")
    assert len(w["Ps"]) >= 1


def test_timelines_with_game_and_condition(kb):
    rows = q(kb, "timeline_info(TL, Game, Cond), member(viscosity=7, Cond)")
    assert sorted(r["TL"] for r in rows) == ["ep-b", "ep-flat"]
    assert rows[0]["Game"] == "pour-no-spill" and rows[0]["Cond"]["viscosity"] == 7
    assert q(kb, "begin('ep-a', B), end('ep-a', E)") == [{"B": 0.0, "E": 8.0}]


def test_unknown_fluent_or_object_is_empty(kb):
    assert q(kb, "holds_tt(flying(mug), I, TL)") == []
    assert q(kb, "holds_tt(contacts(spoon, hand), I, TL)") == []
    assert q(kb, "simulator_value(position(spoon, P), 1.0, TL)") == []


ivs = st.tuples(st.integers(0, 20), st.integers(1, 10)).map(
    lambda t: (t[0] / 4, t[0] / 4 + t[1] / 4))


@settings(max_examples=25, deadline=None)
@given(ivs, ivs)
def test_prolog_relations_agree_with_python(kb, i1, i2):
    a, b = list(i1), list(i2)
    (ans,) = q(kb, f"allen(R, {a}, {b})")
    name = allen_relation(i1, i2)
    assert ans["R"] == {"starts": "allen_starts", "finishes": "allen_finishes"}.get(name, name)
    assert bool(q(kb, f"cooccur({a}, {b})")) == cooccur(i1, i2)


def test_timeline_objects(kb):
    objs = {(a["O"], a["T"]) for a in q(kb, "timeline_object('ep-a', O, T)")}
    assert {("mug", "container"), ("pancake_maker", "surface"), ("hand", "hand"),
            ("mix", "liquid"), ("particle_007", "particle")} <= objs
    assert q(kb, "timeline_object('ep-a', particle_019, T)") == [{"T": "particle"}]


def test_query_table_is_arrow(kb):
    t = kb.query_table("timeline_info(TL, G, C, Trial)")
    assert t.num_rows == 3 and t.column_names == ["TL", "G", "C", "Trial"]
    assert sorted(t.column("Trial").to_pylist()) == [0, 1, 2]


def test_particle_values_come_from_python(kb):
    (a,) = q(kb, "simulator_value(position(particle_019, P), 4.0, 'ep-a')")
    assert len(a["P"]) == 3
    (b,) = q(kb, "simulator_value_tt(position(particle_000, Ps), [3.0, 3.5], 'ep-a')")
    assert 10 < len(b["Ps"]) <= 51
    rows = q(kb, "simulator_value_tt(data(particle_000, D), [0.0, 1.0], 'ep-a')")[0]["D"]
    assert rows[0][0] == 0.0 and rows[0][6] == ["mug"]  # touching the mug at rest
    ts = q(kb, "simulator_value(position(particle_000, P), T, 'ep-a')")
    assert ts[0]["T"] == 0.0 and len(ts) > 50
    assert q(kb, "simulator_value(position(particle_999, P), 1.0, 'ep-a')") == []


# Ends exactly eps (1e-4 s) apart, where `A < B - Eps` and `abs(A - B) =< Eps` rounded
# differently and left some pairs in no relation (issue 18): Prolog answers what Python does.
EPS_APART = [
    ([-0.999, 0.001], [0.0011, 1.001]),
    ([0.0011, 1.001], [-0.999, 0.001]),
    ([8.659, 9.5], [8.6591, 12.0]),
    ([1.001, 2.0], [0.5, 1.0011]),
    ([37.25, 38.0], [37.2501, 38.0001]),
]


@pytest.mark.parametrize("a, b", EPS_APART)
def test_prolog_relations_with_ends_eps_apart_agree_with_python(kb, a, b):
    answers = [x["R"] for x in q(kb, f"allen(R, {a}, {b})")]
    name = allen_relation(a, b)
    assert answers == [{"starts": "allen_starts", "finishes": "allen_finishes"}.get(name, name)]
