"""Red team for the timeline-by-timeline contacts lookup (issue 13, taskgames.pl
``fluent_iv/4``): odd objects and timelines a stranger may put in ``contacts/2`` answer as the
plain lookup did (nothing, or a one-line error), never a traceback or a hang."""

import pytest

from taskgames.kb import KnowledgeBase, QueryError
from tests.kb.conftest import write_pours


@pytest.fixture(scope="module")
def kb(tmp_path_factory):
    with KnowledgeBase.from_store(write_pours(tmp_path_factory.mktemp("store"))) as kb:
        yield kb


@pytest.mark.parametrize("goal", [
    "holds_tt(contacts(mug, hand), I, f(x))",          # a compound where a timeline goes
    "holds_tt(contacts(mug, hand), I, 42)",            # a number
    "holds_tt(contacts(mug, hand), I, 'no such episode')",
    "holds_tt(contacts(1, 2), I, TL)",                  # not atoms: the general clause
    "holds_tt(contacts('', mug), I, TL)",
    f"holds_tt(contacts('{'x' * 5000}', mug), I, TL)",  # a long unknown name
    "holds_tt(contacts(mug, mug), I, TL)",              # an object with itself
    "holds_tt(contacts(tl_span_, series_n), I, TL)",    # internal names as objects
])
def test_odd_objects_and_timelines_answer_nothing(kb, goal):
    assert kb.query(goal) == []


def test_a_cyclic_object_is_refused_in_one_line(kb):
    try:
        out = kb.query("X = f(X), holds_tt(contacts(X, mug), I, TL)")
    except QueryError as err:
        assert "\n" not in str(err)
    else:
        assert out == []


def test_the_real_contacts_still_answer(kb):
    assert len(kb.query("holds_tt(contacts(hand, mug), I, TL)")) == 3
