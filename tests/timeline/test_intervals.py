import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from taskgames.timeline import ALLEN_RELATIONS, Interval, IntervalSet, allen_relation
from taskgames.timeline import relations as R
from taskgames.timeline.intervals import coalesce_grouped, grouped_runs, runs_to_intervals

EPS = 1e-4


def test_interval_rejects_reversed_bounds():
    with pytest.raises(ValueError, match="before its begin"):
        Interval(2.0, 1.0)


def test_coalesce_merges_jitter_then_drops_short():
    s = IntervalSet([0.0, 1.02, 3.0], [1.0, 2.0, 3.05])
    assert s.coalesce(merge_gap=0.05).to_list() == [[0.0, 2.0], [3.0, 3.05]]
    assert s.coalesce(merge_gap=0.05, min_duration=0.1).to_list() == [[0.0, 2.0]]
    assert s.coalesce(merge_gap=0.0).to_list() == s.to_list()


def test_a_gap_of_exactly_the_merge_gap_is_merged_whatever_the_rounding():
    # Times as the simulator makes them: sums of 1 ms steps (data.time), so a gap of 50 steps
    # is 0.05 s give or take rounding; compared exactly, about 40 % of these stayed unmerged.
    t = np.cumsum(np.full(20_000, 1e-3))
    starts = np.arange(0, 19_000, 7)
    for gap_steps, merged in ((50, True), (49, True), (51, False)):
        b1, e1 = t[starts], t[starts + 100]
        b2, e2 = t[starts + 100 + gap_steps], t[starts + 300]
        for i in range(starts.size):
            got = IntervalSet([b1[i], b2[i]], [e1[i], e2[i]]).coalesce(merge_gap=0.05)
            assert (len(got) == 1) == merged, (gap_steps, b2[i] - e1[i])
        # The grouped version (contacts, in) decides alike: one series per start.
        g = np.repeat(np.arange(starts.size), 2)
        b = np.column_stack([b1, b2]).reshape(-1)
        e = np.column_stack([e1, e2]).reshape(-1)
        gg, _, _ = coalesce_grouped(g, b, e, 0.05, 0.0)
        assert gg.size == (starts.size if merged else 2 * starts.size)


def test_set_constructor_merges_overlaps_and_sorts():
    s = IntervalSet([2.0, 0.0, 0.5], [3.0, 1.0, 1.5])
    assert s.to_list() == [[0.0, 1.5], [2.0, 3.0]]


def test_runs_endpoint_convention_sample_and_hold():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    m = np.array([False, True, True, False])
    # True on samples 1..2, false again at t=3: the interval ends at the change time.
    assert runs_to_intervals(t, m, t_end=5.0).to_list() == [[1.0, 3.0]]
    # A fluent still true at the last sample ends at the timeline's end.
    assert runs_to_intervals(t, np.array([0, 0, 0, 1], bool), 5.0).to_list() == [[3.0, 5.0]]


def test_grouped_runs_keep_series_apart():
    g = np.array([0, 0, 1, 1])
    t = np.array([0.0, 1.0, 0.0, 2.0])
    m = np.array([True, True, True, False])
    gg, b, e = grouped_runs(g, t, m, 9.0)
    assert gg.tolist() == [0, 1] and b.tolist() == [0.0, 0.0] and e.tolist() == [9.0, 2.0]


def test_intersection_and_complement():
    a = IntervalSet([0.0, 4.0], [2.0, 6.0])
    b = IntervalSet([1.0], [5.0])
    assert a.intersection(b).to_list() == [[1.0, 2.0], [4.0, 5.0]]
    assert a.complement(0.0, 8.0).to_list() == [[2.0, 4.0], [6.0, 8.0]]
    assert a.contains(2.0) and not a.contains(3.0)


# --- Allen relations against their definitions ------------------------------------------------

times = st.floats(min_value=-100, max_value=100, allow_nan=False)
lengths = st.floats(min_value=3 * EPS, max_value=50, allow_nan=False)


@st.composite
def intervals(draw):
    b = draw(times)
    return (b, b + draw(lengths))


@st.composite
def related_pairs(draw):
    """Pairs that often share endpoints (exactly or within eps), where bugs hide."""
    i1 = draw(intervals())
    b1, e1 = i1
    jitter = st.floats(min_value=-EPS / 2, max_value=EPS / 2, allow_nan=False)
    choice = draw(st.sampled_from(["free", "b=b", "e=e", "e=b", "b=e", "both"]))
    if choice == "free":
        return i1, draw(intervals())
    if choice == "b=b":
        b2 = b1 + draw(jitter)
        return i1, (b2, b2 + draw(lengths))
    if choice == "e=e":
        e2 = e1 + draw(jitter)
        return i1, (e2 - draw(lengths), e2)
    if choice == "e=b":
        b2 = e1 + draw(jitter)
        return i1, (b2, b2 + draw(lengths))
    if choice == "b=e":
        e2 = b1 + draw(jitter)
        return i1, (e2 - draw(lengths), e2)
    return i1, (b1 + draw(jitter), e1 + draw(jitter))


@settings(max_examples=400, deadline=None)
@given(related_pairs())
def test_exactly_one_allen_relation_holds(pair):
    i1, i2 = pair
    holding = [n for n, rel in ALLEN_RELATIONS.items() if rel(i1, i2, EPS)]
    assert len(holding) == 1, (i1, i2, holding)
    assert allen_relation(i1, i2, EPS) == holding[0]


# Ends exactly eps apart (the distance where `a < b - eps` and `|a - b| <= eps` used to round
# differently and leave a pair in no relation), give or take a few units in the last place.
at_eps = st.builds(lambda s, k, u: s * EPS * (1 + k * 2.0**-52) + u,
                   st.sampled_from([-1.0, 1.0]), st.integers(-8, 8),
                   st.sampled_from([0.0, 5e-19, -5e-19]))
bases = st.sampled_from([0.0, 0.001, -0.999, 1.001, 8.659, 37.25, 99.999])


@st.composite
def eps_apart_pairs(draw, min_length):
    b1 = draw(bases)
    e1 = b1 + draw(st.floats(min_value=min_length, max_value=3.0))
    anchor = draw(st.sampled_from([b1, e1])) + draw(at_eps)
    length = draw(st.floats(min_value=min_length, max_value=3.0))
    # The other interval begins or ends eps from one of this one's ends.
    return (b1, e1), (anchor, anchor + length) if draw(st.booleans()) else (anchor - length,
                                                                            anchor)


def test_the_issue_s_pair_has_one_relation():
    a, b = (-0.999, 0.001), (0.0011, 1.001)  # e1 and b2 are 1e-4 apart, give or take rounding
    assert [n for n, rel in ALLEN_RELATIONS.items() if rel(a, b, EPS)] == ["before"]
    assert allen_relation(a, b, EPS) == "before" and allen_relation(b, a, EPS) == "after"


@settings(max_examples=1000, deadline=None)
@given(eps_apart_pairs(2 * EPS * (1 + 1e-9)))
def test_exactly_one_relation_with_ends_eps_apart(pair):
    i1, i2 = pair
    holding = [n for n, rel in ALLEN_RELATIONS.items() if rel(i1, i2, EPS)]
    assert len(holding) == 1, (i1, i2, holding)


@settings(max_examples=500, deadline=None)
@given(eps_apart_pairs(0.0))
def test_some_relation_holds_for_any_two_intervals(pair):
    # Also for intervals shorter than 2 eps (then maybe several); never an error.
    i1, i2 = pair
    assert allen_relation(*pair, EPS) in ALLEN_RELATIONS
    assert R.INVERSE[allen_relation(i1, i2, EPS)] in [
        n for n, rel in ALLEN_RELATIONS.items() if rel(i2, i1, EPS)]


def test_allen_relation_refuses_a_reversed_interval():
    with pytest.raises(ValueError, match=r"\[2.0, 1.0\] ends before it begins"):
        allen_relation((2.0, 1.0), (0.0, 5.0))


@settings(max_examples=300, deadline=None)
@given(related_pairs())
def test_inverse_relations(pair):
    i1, i2 = pair
    assert R.INVERSE[allen_relation(i1, i2, EPS)] == allen_relation(i2, i1, EPS)


@settings(max_examples=300, deadline=None)
@given(intervals(), st.floats(min_value=0, max_value=EPS * 0.99, allow_nan=False))
def test_tolerance_equal_within_eps_not_beyond(i, d):
    b, e = i
    assert R.equals(i, (b + d, e - d), EPS)
    assert R.meets(i, (e + d, e + 10), EPS)
    assert not R.meets(i, (e + 2 * EPS, e + 10), EPS)
    assert R.before(i, (e + 2 * EPS, e + 10), EPS)


@settings(max_examples=300, deadline=None)
@given(related_pairs())
def test_definitions_by_endpoints(pair):
    (b1, e1), (b2, e2) = pair
    eq = lambda a, b: abs(a - b) <= EPS  # noqa: E731
    lt = lambda a, b: a < b - EPS  # noqa: E731
    assert R.before((b1, e1), (b2, e2), EPS) == lt(e1, b2)
    assert R.meets((b1, e1), (b2, e2), EPS) == eq(e1, b2)
    assert R.overlaps((b1, e1), (b2, e2), EPS) == (lt(b1, b2) and lt(b2, e1) and lt(e1, e2))
    assert R.during((b1, e1), (b2, e2), EPS) == (lt(b2, b1) and lt(e1, e2))
    assert R.cooccur((b1, e1), (b2, e2), EPS) == lt(max(b1, b2), min(e1, e2))
    # The paper's starts/finishes: Allen's strict ones or equals.
    assert R.paper_starts((b1, e1), (b2, e2), EPS) == (
        R.starts((b1, e1), (b2, e2), EPS) or R.equals((b1, e1), (b2, e2), EPS))
    assert R.paper_finishes((b1, e1), (b2, e2), EPS) == (
        R.finishes((b1, e1), (b2, e2), EPS) or R.equals((b1, e1), (b2, e2), EPS))


def test_paper_starts_accepts_whole_timeline():
    tl = (0.0, 8.0)
    assert R.paper_starts((0.0, 8.0), tl) and not R.starts((0.0, 8.0), tl)
    assert R.paper_starts((0.00005, 3.0), tl)
    assert not R.paper_starts((0.001, 3.0), tl)
