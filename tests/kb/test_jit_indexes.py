"""The JIT index fl2/6 gets at load (issue 13): the first index SWI-Prolog makes for a
predicate decides the later ones, and after queries that bound only a particle, the pour
rule's lookups by particle and timeline got an index on the timeline alone (III-C ten times
slower in that worker from then on; seen over 80 synthetic episodes, not over the few here,
where SWI-Prolog makes the right index either way). The load makes the index on both first."""

import pytest

from taskgames.kb import POUR_RULE, KnowledgeBase
from taskgames.kb import prolog_engine as engine
from tests.kb.conftest import write_pours


def _indexes() -> list[str]:
    (a,) = engine.prolog().query(
        "predicate_property(tg_kb:fl2(_, _, _, _, _, _), indexed(L)), "
        "findall(S, (member(I-_, L), term_string(I, S)), Ss)")
    return [engine.text(s) for s in a["Ss"]]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return write_pours(tmp_path_factory.mktemp("store"), n=4)


def test_particle_and_timeline_index_is_made_at_load_and_kept(store):
    with KnowledgeBase.from_store(store, rules=[POUR_RULE], isolated=False) as kb:
        assert "multi([2,4])" in _indexes()
        before = kb.query("occurs(pour(M, P))")
        for _ in range(5):  # what used to leave fl2/6 with the wrong index
            kb.query("hasType(Mix, liquid), partOf(X, Mix), holds_tt(in(X, Mug), I, TL)")
        assert "multi([2,4])" in _indexes()
        assert kb.query("occurs(pour(M, P))") == before and before


@pytest.mark.parametrize("pair", [("mug", "hand"), ("hand", "mug"), ("mug", "pancake_maker"),
                                  ("mug", "particle_000"), ("particle_000", "mug"),
                                  ("hand", "hand")])
def test_contacts_over_every_timeline_are_those_of_each_timeline_in_order(store, pair):
    # Over every timeline, contacts of two named objects are looked up timeline by timeline
    # (from bcontact/5 between bodies, else by fl2/6's index on 2+4), not through a new index
    # on 2+3 that SWI-Prolog 9.0.4 answered by walking every clause for its first five calls.
    a, b = pair
    with KnowledgeBase.from_store(store, isolated=False) as kb:
        made = set(_indexes())  # the engine's: earlier tests' queries may have made more
        every = kb.query(f"holds_tt(contacts({a}, {b}), I, TL)")
        each = [{"I": s["I"], "TL": t["TL"]} for t in kb.query("timeline(TL)")
                for s in kb.query(f"holds_tt(contacts({a}, {b}), I, '{t['TL']}')")]
        assert every == each
        assert (len(every) > 0) == (pair in {("mug", "hand"), ("hand", "mug"),
                                             ("mug", "particle_000"), ("particle_000", "mug")})
        assert set(_indexes()) == made
