"""Red team: in/2 goals of odd shapes through the timeline-by-timeline lookup of the particles'
in/2 facts (issue 13): each gives no answers or one clear refusal, and the knowledge base keeps
answering; nothing can reset or drop its facts."""

import pytest

from taskgames.kb import KnowledgeBase, QueryError
from tests.kb.conftest import write_pours


@pytest.fixture(scope="module")
def kb(tmp_path_factory):
    with KnowledgeBase.from_store(write_pours(tmp_path_factory.mktemp("store"), n=2),
                                  progress=False) as kb:
        yield kb


@pytest.mark.parametrize("goal", ["holds_tt(in(X, C), I, 42)", "holds_tt(in(f(Y), C), I, TL)",
                                  "holds_tt(in(X, C), I, [a|b])", "holds_tt(in([], C), I, TL)",
                                  "holds_tt(in([_|_], C), I, TL)", "holds_tt(in(X, 3.5), I, TL)"])
def test_odd_in_goals_answer_nothing(kb, goal):
    assert kb.query(goal, timeout=5) == []


@pytest.mark.parametrize("goal, says", [
    ("holds_tt(in(X, C), foo, TL)", "interval"),
    ("holds_tt(in(X, C), I, TL), abolish(fl2/6)", "abolish"),
    ("tg_kb:tg_reset", "module-qualified"),
    ("tg_reset", "unknown predicate"),
    ("retractall(fl2(_, _, _, _, _, _))", "retractall"),
])
def test_goals_that_would_break_the_lookup_are_refused_in_one_line(kb, goal, says):
    before = kb.query("holds_tt(in(X, mug), I, TL)")
    with pytest.raises(QueryError) as exc:
        kb.query(goal, timeout=5)
    assert says in str(exc.value) and "\n" not in str(exc.value)
    assert kb.query("holds_tt(in(X, mug), I, TL)") == before and before
