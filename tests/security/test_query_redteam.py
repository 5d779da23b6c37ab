"""Red team: hostile goals through the Python API (issue 12). Each is refused or bounded, and
the knowledge base still answers a normal query correctly afterwards."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import pytest

from taskgames.kb import KnowledgeBase, QueryError
from taskgames.timeline.synthetic import scripted_pour

DEEP = "numlist(1,300000,L), foldl([_,A,f(A)]>>true, L, a, T), "


@pytest.fixture(scope="module")
def kb():
    k = KnowledgeBase.from_episodes([scripted_pour(episode_id="ep-a"),
                                     scripted_pour(episode_id="ep-b", trial=1)])
    yield k
    k.close()


def still_serves(kb):
    assert kb.query("timeline(TL)") == [{"TL": "ep-a"}, {"TL": "ep-b"}]


def refused(kb, goal, kind, **kw):
    t0 = time.monotonic()
    with pytest.raises(QueryError) as e:
        kb.query(goal, **kw)
    took = time.monotonic() - t0
    assert e.value.kind == kind, e.value.message
    assert "\n" not in e.value.message
    still_serves(kb)
    return e.value.message, took


@pytest.mark.parametrize("level", ["error", "warning", "informational"])
def test_print_message_format_shell_escape(kb, tmp_path, level):
    marker = tmp_path / "pwned.txt"
    goal = f"print_message({level}, format(\"~@\", [shell('id > {marker}')]))"
    msg, _ = refused(kb, goal, "sandbox")
    assert "print_message/2" in msg
    assert not marker.exists()


@pytest.mark.parametrize("goal", [
    "format(atom(A), \"~@\", [shell(ls)])",
    "with_output_to(string(S), shell(ls))",
    "use_module(library(process))",
    "use_module(library(http/http_open))",
    "process_create(path(id), [], [])",
    "sleep(30)",
    "catch((repeat, fail), _, true), repeat, fail",
    "catch_with_backtrace(true, _, true)",
    "setup_call_cleanup(true, true, shell(ls))",
    "term_to_atom(T, 'f(x)')",
    "read_term(user_input, T, [])",
    "nb_setval(k, 1)",
    "assertz(foo(1))",
    "halt",
    "call(shell, ls)",
    "maplist(shell, [ls])",
    "findall(X, shell(X), L)",
    "G = shell(ls), call(G)",
    "X = [shell], maplist(call, X)",
    "foldl(call, [shell], a, b)",
    "tg_kb:tg_reset",
    "system:shell(ls)",
    "phrase(shell, [a], R)",
    "aggregate_all(count, shell(ls), N)",
    "\\+ \\+ shell(ls)",
    "tab(3)",
    "thread_create(true, _, [])",
])
def test_off_the_allowlist(kb, goal):
    refused(kb, goal, "sandbox")


def test_time_limit_cannot_be_caught_or_outlasted(kb):
    _, took = refused(kb, "repeat, fail", "timeout", timeout=1.0)
    assert took < 2.0
    # Big-integer arithmetic runs in C, where Prolog's own alarm may not reach it; then the
    # worker is killed at the deadline. Either way the caller waits at most the limit + 1 s.
    _, took = refused(kb, "X is 2**100000000, Y is X*X, Z is Y*Y", "timeout", timeout=1.0)
    assert took < 2.0


def test_memory_is_bounded(kb):
    _, took = refused(kb, "length(L, 200000000)", "memory", timeout=20)
    assert took < 10
    goal = ("numlist(1,30,Ns), foldl([_,S0,S]>>string_concat(S0,S0,S), Ns, \"ab\", R), "
            "string_length(R,L)")
    with pytest.raises(QueryError) as e:
        kb.query(goal, timeout=3)
    assert e.value.kind in ("memory", "timeout")
    still_serves(kb)


def test_deep_terms_do_not_kill_the_caller(kb):
    pid = os.getpid()
    # A term 300,000 deep (what once ended the whole process with SIGSEGV through
    # term_to_atom): refused, or answered with an error printed cut short.
    refused(kb, DEEP + "term_to_atom(T, A)", "sandbox", timeout=20)
    msg, _ = refused(kb, DEEP + "atom_length(T, N)", "type", timeout=20)
    assert "..." in msg and len(msg) < 2000
    assert os.getpid() == pid


def test_a_crashing_worker_is_replaced(kb):
    # What a C-stack overflow in the worker looks like from here: SIGSEGV mid-query.
    threading.Timer(0.3, os.kill, (kb.worker_pid, signal.SIGSEGV)).start()
    t0 = time.monotonic()
    with pytest.raises(QueryError) as e:
        kb.query("repeat, fail", timeout=5)
    assert e.value.kind == "crashed" and "SIGSEGV" in e.value.message
    assert "replaced" in e.value.message and time.monotonic() - t0 < 2.0
    still_serves(kb)


def test_killed_worker_is_back_fast(kb):
    t0 = time.monotonic()
    os.kill(kb.worker_pid, signal.SIGKILL)
    kb._worker._proc.wait(timeout=2)  # dead while idle (say, the OOM killer)
    still_serves(kb)
    assert time.monotonic() - t0 < 2.0


@pytest.mark.parametrize("kw, what", [
    ({"timeout": 0}, "timeout"), ({"timeout": -1}, "timeout"),
    ({"timeout": float("nan")}, "timeout"), ({"timeout": float("inf")}, "timeout"),
    ({"timeout": 1e9}, "timeout"), ({"timeout": "abc"}, "timeout"),
    ({"timeout": True}, "timeout"),
    ({"limit": 0}, "limit"), ({"limit": -1}, "limit"), ({"limit": 2.5}, "limit"),
    ({"limit": True}, "limit"),
])
def test_bad_parameters(kb, kw, what):
    msg, _ = refused(kb, "timeline(TL)", "parameter", **kw)
    assert msg.startswith(what) and repr(next(iter(kw.values()))) in msg


@pytest.mark.parametrize("goal, kind", [
    ("timeline(TL)\x00, shell(ls)", "syntax"),
    ("X = '\udc80'", "syntax"),
    (42, "parameter"),
    (None, "parameter"),
    ("x" * 200_000, "parameter"),
    ("true. shell('touch pwned')", "syntax"),
    ("timeline(TL). ", None),
    ("", "syntax"),
    (".", "syntax"),
])
def test_bad_goal_text(kb, goal, kind):
    if kind is None:
        assert len(kb.query(goal)) == 2
        return
    refused(kb, goal, kind)


def test_too_many_answers():
    with KnowledgeBase.from_episodes([scripted_pour(episode_id="ep-a")],
                                     max_answer_chars=10_000) as small:
        with pytest.raises(QueryError) as e:
            small.query("between(1, 100000, X)")
        assert e.value.kind == "too_many_answers" and "MB" in e.value.message
        assert small.query("between(1, 3, X)") == [{"X": 1}, {"X": 2}, {"X": 3}]


def test_limit_truncates(kb):
    assert kb.query("between(1, 10, X)", limit=3) == [{"X": 1}, {"X": 2}, {"X": 3}]
    assert kb.truncated


def test_no_file_outside_the_store_is_created(kb, tmp_path):
    before = set(Path("/tmp").iterdir())
    for goal in ["open('/tmp/tg-redteam', write, S)", "tmp_file_stream(text, F, S)",
                 "delete_file('/etc/hostname')", "make_directory('/tmp/tg-redteam-d')"]:
        refused(kb, goal, "sandbox")
    assert set(Path("/tmp").iterdir()) - before <= {p for p in set(Path("/tmp").iterdir())
                                                    if p.name.startswith("pytest")}


def test_huge_answers_stop_early_not_at_the_memory_limit():
    with KnowledgeBase.from_episodes([scripted_pour(episode_id="ep-a")],
                                     max_answer_chars=1_000_000) as small:
        t0 = time.monotonic()
        with pytest.raises(QueryError) as e:
            small.query("between(1, 100000000, X)", timeout=60)
        assert e.value.kind == "too_many_answers" and time.monotonic() - t0 < 5
        assert small.query("between(1, 2, X)") == [{"X": 1}, {"X": 2}]
