"""Red team for values sent by reference without their rows built (issue 13, runner.pl
``unseen_values/3``): the internal predicates behind it cannot be called from a query, and a
query that spells the reference term itself gets it back as text, never as rows."""

import pytest

from taskgames.kb import KnowledgeBase, QueryError
from tests.kb.conftest import write_pours


@pytest.fixture(scope="module")
def kb(tmp_path_factory):
    with KnowledgeBase.from_store(write_pours(tmp_path_factory.mktemp("store"))) as kb:
        yield kb


@pytest.mark.parametrize("goal", [
    "simulator_value_ref(position(mug, P), I, TL)",
    "tg_kb:simulator_value_ref(position(mug, P), I, TL)",
    "tg_kb:unseen_values(G, G, G1)",
    "tl_span_(TL, B, E)",
    "tg_kb:tl_span_(TL, B, E)",
    "call(simulator_value_ref, position(mug, P), I, TL)",
])
def test_the_internal_predicates_are_refused(kb, goal):
    with pytest.raises(QueryError) as err:
        kb.query(goal)
    assert "\n" not in str(err.value) and ("unknown predicate" in str(err.value)
                                           or "refused" in str(err.value))


def test_a_spelled_reference_is_text_not_rows(kb):
    forged = "tg_rows(position, 'ep-0', mug, 1, 3)"
    assert kb.query(f"X = {forged}") == [{"X": "tg_rows(position,'ep-0',mug,1,3)"}]
    # bound after a real value: the real rows are compared with the forged term, no match
    assert kb.query(f"simulator_value_tt(position(mug, P), I, 'ep-0'), P = {forged}") == []
    rows = kb.query("simulator_value_tt(position(mug, P), [0.0, 0.05], 'ep-0')")
    assert rows and all(isinstance(r, list) and len(r) == 3 for r in rows[0]["P"])


def test_a_long_conjunction_and_an_alias_do_not_fool_the_rewrite(kb):
    # Thousands of conjuncts are walked once (the query size limit bounds them); a value
    # bound to another variable before or after is looked at again and comes back whole.
    sv = "simulator_value_tt(position(mug, P), [0.0, 0.05], 'ep-0')"
    assert len(kb.query(", ".join(["true"] * 1000) + f", {sv}")) == 1
    before, after = kb.query(f"X = P, {sv}"), kb.query(f"{sv}, X = P")
    assert before[0]["X"] == before[0]["P"] == after[0]["X"] == after[0]["P"]
    assert isinstance(after[0]["X"], list) and len(after[0]["X"][0]) == 3
    with pytest.raises(QueryError) as err:
        kb.query(", ".join(["true"] * 20000) + f", {sv}")
    assert "characters long" in str(err.value)
