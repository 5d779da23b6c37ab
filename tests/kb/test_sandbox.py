"""Hostile and bad queries and rule files: refused with a clear error, never a crash."""

import pytest

from taskgames.kb import QueryError


def refused(kb, goal, kind="sandbox", **kw):
    with pytest.raises(QueryError) as e:
        kb.query(goal, **kw)
    assert e.value.kind == kind, e.value.message
    return e.value.message


@pytest.mark.parametrize("goal", [
    "shell('touch /tmp/taskgames-pwned')",
    "shell('ls', S)",
    "open('/etc/passwd', read, S)",
    "read_file_to_string('/etc/passwd', S, [])",
    "consult('/etc/passwd')",
    "load_files(['/tmp/evil.pl'], [])",
    "use_module(library(process)), process_create(path(ls), [], [])",
    "tcp_connect(localhost:80, S, [])",
    "assertz(tg_kb:fl2(contacts, a, b, x, 0.0, 1.0))",
    "retractall(tg_kb:tl_info(_, _, _, _, _, _))",
    "asserta(holds_tt(x, y, z))",
    "halt",
    "call(shell, 'ls')",
    "G = shell('ls'), call(G)",
    "setenv('X', 1)",
])
def test_hostile_goals_are_refused(kb, goal):
    msg = refused(kb, goal)
    assert "refused by the sandbox" in msg
    # Nothing ran: the KB still answers.
    assert kb.query("timeline(TL)")


def test_refusal_names_the_predicate(kb):
    assert "open/3" in refused(kb, "open('/etc/passwd', read, S)")


def test_time_limit(kb):
    msg = refused(kb, "repeat, fail", kind="timeout", timeout=0.3)
    assert "time limit" in msg
    assert kb.query("timeline('ep-a')") == [{}]


def test_syntax_error_says_where(kb):
    msg = refused(kb, "holds_tt(contacts(mug hand), I, TL)", kind="syntax")
    assert "at character 21" in msg and "<here>" in msg
    # The paper's spaced notation is not Prolog: the error points at the space.
    assert "character" in refused(kb, "holds_tt (contacts(mug, hand), I, TL)", kind="syntax")


def test_unknown_predicate_is_a_clear_error(kb):
    msg = refused(kb, "hold_tt(contacts(mug, hand), I, TL)", kind="unknown_predicate")
    assert "hold_tt/3" in msg


def test_bad_interval_is_a_type_error(kb):
    refused(kb, "holds_tt(held(hand, mug), 3.0, TL)", kind="type")


def test_empty_query(kb):
    refused(kb, "   ", kind="syntax")


def _rules(tmp_path, text):
    p = tmp_path / "rules.pl"
    p.write_text(text)
    return p


def test_rule_file_directive_refused(kb, tmp_path):
    with pytest.raises(QueryError) as e:
        kb.load_rules(_rules(tmp_path, ":- shell('touch /tmp/x').\nok(1).\n"))
    assert e.value.kind == "rules" and "directives are not allowed" in e.value.message
    assert "rules.pl:1" in e.value.message


def test_rule_file_unsafe_body_refused(kb, tmp_path):
    with pytest.raises(QueryError) as e:
        kb.load_rules(_rules(tmp_path, "sneaky(X) :- shell(X).\n"))
    assert e.value.kind == "rules" and "refused" in e.value.message


def test_rule_file_cannot_redefine_kb_or_builtins(kb, tmp_path):
    with pytest.raises(QueryError, match="before/2 is a built-in or knowledge base"):
        kb.load_rules(_rules(tmp_path, "before(_, _).\n"))
    with pytest.raises(QueryError, match="atom_length/2"):
        kb.load_rules(_rules(tmp_path, "atom_length(_, 3).\n"))


def test_missing_rule_file(kb, tmp_path):
    with pytest.raises(QueryError, match="does not exist") as e:
        kb.load_rules(tmp_path / "nope.pl")
    assert e.value.kind == "rules"


def test_user_rules_extend_fluents_and_events(kb, tmp_path):
    kb.load_rules(_rules(tmp_path, """
pouring_pose(O, I, TL) :- holds_tt(tilted(O, pi/6), I1, TL),
    holds_tt(above(O, pancake_maker), I2, TL), interval_intersection(I1, I2, I).
holds_tt(pouring(O), I, TL) :- pouring_pose(O, I, TL).
occurs(big_spill(TL)) :- occurs(spill(mug, table), [B, E], TL), E - B > 0.2.
"""))
    a = kb.query("holds_tt(pouring(mug), I, 'ep-a')")
    assert len(a) == 1 and a[0]["I"][0] == pytest.approx(3.0, abs=0.011)
    assert kb.query("holds(pouring(mug), 4.0, TL)", distinct=True) == [{"TL": "ep-a"},
                                                                         {"TL": "ep-b"}]
    assert {"TL": "ep-a"} in kb.query("occurs(big_spill(TL))")


def test_shipped_example_rule_file(kb):
    from taskgames.kb.paper import EXAMPLES

    kb.load_rules(EXAMPLES / "pouring_pose.pl")
    assert {a["TL"] for a in kb.query("holds_tt(pouring(mug), I, TL)")} == {"ep-a", "ep-b"}


@pytest.mark.parametrize("goal", [
    "tg_kb:assert_fact(fl2(contacts, a, b, x, 0.0, 1.0))",
    "tg_kb:tg_load_facts('/etc/passwd')",
    "tg_kb:tg_reset",
    "lists:append(X, Y, [a])",
])
def test_module_qualified_goals_are_refused(kb, goal):
    assert "module-qualified" in refused(kb, goal)
    assert len(kb.query("timeline(TL)")) == 3


def test_output_predicates_are_refused(kb, capfd):
    assert "writes output" in refused(kb, "writeln(hello), X = 1")
    assert "hello" not in capfd.readouterr().out


def test_odd_names_survive_the_fact_file():
    from taskgames.kb import KnowledgeBase
    from taskgames.timeline.synthetic import scripted_pour

    odd = KnowledgeBase.from_episodes([scripted_pour(episode_id="it's a \\ test-ü")])
    assert odd.query("timeline(TL)") == [{"TL": "it's a \\ test-ü"}]
