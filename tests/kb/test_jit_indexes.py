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
