"""A new query worker's start is limited by the CPU it uses, not the wall clock (issue 13): on
a loaded machine a worker loading a large store gets a fraction of a core, and a wall-clock
limit stopped 1,000 episodes' first load; a worker that uses its CPU budget, or stays silent
for many times that, is still stopped."""

import os
import signal
import threading
import time

import pytest

import taskgames.kb.isolated as isolated
from taskgames.kb import KnowledgeBase, QueryError
from taskgames.kb.isolated import QueryWorker


def test_a_worker_held_up_longer_than_its_budget_still_starts(facts, monkeypatch):
    # Stopped (as a busy machine would hold it up) for twice its CPU budget of wall time.
    monkeypatch.setattr(isolated, "START_TIMEOUT", 1.5)
    w = QueryWorker(facts, "tg_q1", lambda *a: None)
    try:
        os.kill(w.pid, signal.SIGSTOP)
        threading.Timer(3.0, os.kill, (w.pid, signal.SIGCONT)).start()
        t0 = time.monotonic()
        w._ensure_ready()
        assert time.monotonic() - t0 >= 2.9
        out = w.query("timeline(TL) .", timeout=5, limit=10, max_chars=10**6)
        assert out["answers"] == [{"TL": "ep-a"}]
    finally:
        w.close()


def test_a_worker_that_uses_up_its_cpu_budget_is_stopped(monkeypatch):
    # Python and SWI-Prolog take far more than 10 ms of CPU to start.
    monkeypatch.setattr(isolated, "START_TIMEOUT", 0.01)
    with pytest.raises(QueryError) as err:
        KnowledgeBase([])
    assert "did not start" in err.value.message


def test_a_silent_worker_is_stopped_after_its_wall_limit(facts, monkeypatch):
    monkeypatch.setattr(isolated, "START_TIMEOUT", 0.2)
    wall = (0.2 + facts.stat().st_size / 2e6) * isolated.START_WALL_FACTOR
    w = QueryWorker(facts, "tg_q1", lambda *a: None)
    try:
        os.kill(w.pid, signal.SIGSTOP)  # uses no CPU at all
        t0 = time.monotonic()
        with pytest.raises(QueryError) as err:
            w._ensure_ready()
        took = time.monotonic() - t0
        assert "did not start" in err.value.message
        assert wall - 0.5 < took < wall + 5
    finally:
        w.close()
