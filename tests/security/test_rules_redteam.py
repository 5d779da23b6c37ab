"""Red team: hostile rule files (issue 12). Refused with file:line, nothing of a refused file
stays behind, and the knowledge base still answers afterwards."""

from __future__ import annotations

import pytest

from taskgames.kb import KnowledgeBase, QueryError
from taskgames.timeline.synthetic import scripted_pour


@pytest.fixture()
def kb():
    k = KnowledgeBase.from_episodes([scripted_pour(episode_id="ep-a")])
    yield k
    k.close()


def load(kb, tmp_path, text: str | bytes, kind="rules"):
    p = tmp_path / "evil.pl"
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(QueryError) as e:
        kb.load_rules(p)
    assert e.value.kind == kind, e.value.message
    assert "evil.pl" in e.value.message and "\n" not in e.value.message
    assert kb.query("timeline(TL)") == [{"TL": "ep-a"}]
    return e.value.message


def test_shell_escape_through_a_rule(kb, tmp_path):
    marker = tmp_path / "pwned.txt"
    msg = load(kb, tmp_path, f"go :- print_message(error, format(\"~@\", [shell('id > "
                             f"{marker}')])).\n")
    assert "evil.pl:1" in msg and "print_message/2" in msg
    assert not marker.exists()


def test_uncatchable_loop_rule_refused(kb, tmp_path):
    assert "catch/3" in load(kb, tmp_path, "forever :- catch(loop, _, true), forever.\n")


def test_module_qualified_head(kb, tmp_path):
    assert "module-qualified" in load(kb, tmp_path, "user:newthing(1).\n")
    with pytest.raises(QueryError) as e:
        kb.query("newthing(X)")
    assert e.value.kind == "unknown_predicate"


def test_grammar_rules_are_translated(kb, tmp_path):
    p = tmp_path / "g.pl"
    p.write_text("greet --> [hello], who.\nwho --> [world].\n")
    kb.load_rules(p)
    assert kb.query("phrase(greet, [hello, world])") == [{}]
    assert kb.query("phrase(greet, [hello, moon])") == []


def test_syntax_error_has_file_line_column(kb, tmp_path):
    msg = load(kb, tmp_path, "ok(1).\nbad(X) :- X = = 1.\n", kind="syntax")
    assert "evil.pl:2:" in msg and "syntax error" in msg


def test_refused_file_leaves_nothing_behind(kb, tmp_path):
    load(kb, tmp_path, "fine(1).\nsneaky(X) :- shell(X).\n")
    for goal in ("fine(X)", "sneaky(ls)"):
        with pytest.raises(QueryError) as e:
            kb.query(goal)
        assert e.value.kind == "unknown_predicate"


def test_not_utf8(kb, tmp_path):
    assert "not UTF-8" in load(kb, tmp_path, b"name('caf\xe9').\n")


@pytest.mark.parametrize("text, needle", [
    (":- initialization(shell(ls)).\n", "directives are not allowed"),
    ("?- shell(ls).\n", "queries are not allowed"),
    ("member(X, [X]).\n", "member/2 is a built-in"),
    ("holds(_, _, _).\n", "holds/3 is a built-in or knowledge base"),
    ("p :- G = shell(ls), call(G).\n", "built at run time"),
    ("p :- assertz(q).\n", "assertz/1"),
    ("p :- tg_kb:tg_reset.\n", "module-qualified"),
    ("p :- open('/etc/passwd', read, _).\n", "open/3"),
    ("message_hook(_, _, _) :- shell(ls).\n", "shell/1"),
    ("p(X) :- X.\n", "built at run time"),
    ("ok(1).\x00\n", "NUL"),
])
def test_refused_rules(kb, tmp_path, text, needle):
    assert needle in load(kb, tmp_path, text)


def test_rules_survive_a_worker_restart(kb, tmp_path):
    p = tmp_path / "good.pl"
    p.write_text("two(X) :- X is 1 + 1.\n")
    kb.load_rules(p)
    with pytest.raises(QueryError):
        kb.query("repeat, fail", timeout=0.3)
    kb._worker._restart()
    assert kb.query("two(X)") == [{"X": 2}]
