"""How answers travel from the worker (issue 13): repeated answers sent once, atoms
remembered as plain for the query, rows by reference filled from indexes read on demand (at
most KEEP_INDEXES held), and a first load from a store that keeps none of the indexes it read.
The answers are those of the plain encoding in every case."""

import pytest

import taskgames.kb.knowledge_base as kbmod
from taskgames.kb import PAPER_QUERIES, KnowledgeBase, QueryError
from taskgames.kb.store_facts import CACHE_DIR
from tests.kb.conftest import write_pours


@pytest.fixture(scope="module")
def empty():
    with KnowledgeBase([]) as kb:
        yield kb


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = write_pours(tmp_path_factory.mktemp("store"))
    return root


def test_repeated_answers_come_back_whole_and_separate(empty):
    vals = "[a, a, b, b, b, 1, 1, 1.0, 1.0, \"s\", \"s\", 'x\"y', 'x\"y', [1], [1], a]"
    out = empty.query(f"member(X, {vals})")
    assert [a["X"] for a in out] == ["a", "a", "b", "b", "b", 1, 1, 1.0, 1.0, "s", "s",
                                     'x"y', 'x"y', [1], [1], "a"]
    assert isinstance(out[6]["X"], int) and isinstance(out[8]["X"], float)
    out[0]["X"] = "changed"  # a copy, not the same dict twice
    assert out[1] == {"X": "a"}
    assert empty.query("member(_, [1, 2, 3])") == [{}, {}, {}]
    two = empty.query("member(X-Y, [p-q, p-q, p-r, p-q])")
    assert two == [{"X": "p", "Y": "q"}] * 2 + [{"X": "p", "Y": "r"}, {"X": "p", "Y": "q"}]


def test_atoms_needing_escapes_stay_escaped_after_plain_ones(empty):
    atoms = ["plain", 'quo"te', "plain", "back\\slash", "new\nline", "plain", 'quo"te']
    goal = "member(X, [plain, 'quo\"te', plain, 'back\\\\slash', 'new\\nline', plain, " \
           "'quo\"te'])"
    assert [a["X"] for a in empty.query(goal)] == atoms


def test_repeats_still_count_against_the_answer_size_limit():
    with KnowledgeBase([], max_answer_chars=1000) as kb:
        with pytest.raises(QueryError) as err:
            kb.query("between(1, 100000, _)", limit=1_000_000)
    assert err.value.kind == "too_many_answers"


def test_a_run_of_repeats_travels_as_one_number(empty):
    # The worker's own reply: one answer, then the length of the run (not one item each).
    w = empty._worker
    raw = w.query("between(1, 10000, _), X = a .", timeout=5, limit=100_000,
                  max_chars=10**6, refs=True)
    assert raw["answers"] == [{"X": "a"}, 9999] and raw["repeats"] is True
    out = empty.query("between(1, 10000, _), member(X, [a, a, b])")
    assert len(out) == 30000 and out[:4] == [{"X": "a"}, {"X": "a"}, {"X": "b"}, {"X": "a"}]
    assert len({id(a) for a in out}) == 30000  # each answer its own dict


def test_a_run_costs_two_characters_per_repeat_as_before():
    # 9,999 repeats are 20,000 characters of the limit (",0" each, the old encoding) and
    # pass under 30,000; twice as many do not, though the text itself is a few bytes.
    with KnowledgeBase([], max_answer_chars=30_000) as kb:
        assert len(kb.query("between(1, 10000, _)", limit=10**6)) == 10000
        with pytest.raises(QueryError) as err:
            kb.query("between(1, 20000, _)", limit=10**6)
    assert err.value.kind == "too_many_answers"


def test_first_load_keeps_no_indexes_and_reads_them_on_demand(store):
    goal = PAPER_QUERIES["III-D"]
    with KnowledgeBase.from_store(store, rows_by_reference=False) as text:
        expected = text.query(goal)
    assert expected
    import shutil

    shutil.rmtree(store / CACHE_DIR, ignore_errors=True)
    with KnowledgeBase.from_store(store) as kb:  # no facts cache: the indexes were read
        assert kb.n_facts is None and not kb.indexes and kb._refs()
        assert kb.query(goal) == expected
        assert set(kb.indexes) == {"ep-0", "ep-1", "ep-2"}  # read for the rows
        kb.indexes.clear()
        assert kb.indexes["ep-1"].id == "ep-1"  # kb.indexes[id] reads one too
        with pytest.raises(KeyError):
            kb.indexes["no-such-episode"]


def test_at_most_keep_indexes_are_held(store, monkeypatch):
    goal = PAPER_QUERIES["IV-A"]
    with KnowledgeBase.from_store(store, rows_by_reference=False) as text:
        expected = text.query(goal)
    monkeypatch.setattr(kbmod, "KEEP_INDEXES", 1)
    with KnowledgeBase.from_store(store) as kb:
        assert kb.query(goal) == expected
        assert len({a["TL"] for a in expected}) > 1 and len(kb.indexes) == 1


def test_values_nothing_else_looks_at_are_not_built_in_prolog(store):
    # A simulator_value_tt/3 conjunct whose value occurs nowhere else in the goal goes by
    # reference without its rows built in the worker; one looked at again is built as before.
    from taskgames.kb import prolog_engine as engine

    with KnowledgeBase.from_store(store, isolated=False):
        def rewritten(goal: str) -> str:
            (a,) = engine.prolog().query(
                f"term_string(G, {engine.quote(goal)}), tg_kb:unseen_values(G, G, G1), "
                "with_output_to(string(S), print(G1))")
            return engine.text(a["S"])

        assert "simulator_value_ref(data" in rewritten(PAPER_QUERIES["IV-A"])
        assert rewritten(PAPER_QUERIES["III-D"]).count("simulator_value_ref(") == 2
        for looked_at in ("simulator_value_tt(position(mug, P), I, TL), P = [_|_]",
                          "findall(P, simulator_value_tt(position(mug, P), I, TL), L)",
                          "simulator_value_tt(position(mug, [P|_]), I, TL)",
                          "( simulator_value_tt(position(mug, P), I, TL) ; true )"):
            assert "simulator_value_ref" not in rewritten(looked_at), looked_at
    goals = [PAPER_QUERIES["IV-A"], PAPER_QUERIES["III-D"],
             "simulator_value_tt(position(mug, P), [1.0, 1.5], TL), length(P, N)",
             "member(O, [mug, hand]), simulator_value_tt(data(O, D), [0.5, 0.9], 'ep-1')"]
    with KnowledgeBase.from_store(store, rows_by_reference=False) as text:
        expected = [text.query(g) for g in goals]
        expected_distinct = text.query(goals[0], distinct=True)
    with KnowledgeBase.from_store(store) as kb:
        assert kb._refs()
        for g, want in zip(goals, expected, strict=True):
            assert want and kb.query(g) == want, g
        assert kb.query(goals[0], distinct=True) == expected_distinct
