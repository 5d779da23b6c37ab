"""A worker started ahead (``prestart``) serves the next knowledge base of its process and
nothing else; one never used does not outlive its starter; a closed worker exits at once with
status 0 (issue 13: the cold ``taskgames query``)."""

import os
import subprocess
import sys
import time

import taskgames.kb.isolated as isolated
from taskgames.kb.isolated import QueryWorker, prestart


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_the_next_worker_is_the_one_started_ahead_and_a_second_starts_its_own(facts):
    prestart()
    ahead = isolated._spare[1].pid
    prestart()  # one spare at a time: a second call keeps the first
    assert isolated._spare[1].pid == ahead
    first = QueryWorker(facts, "tg_q1", lambda *a: None)
    second = QueryWorker(facts, "tg_q1", lambda *a: None)
    try:
        assert first.pid == ahead and second.pid != ahead
        for w in (first, second):
            out = w.query("timeline(TL) .", timeout=5, limit=10, max_chars=10**6)
            assert out["answers"] == [{"TL": "ep-a"}]
    finally:
        procs = [first._proc, second._proc]
        first.close()
        second.close()
    assert [p.returncode for p in procs] == [0, 0]  # the exit frame, not the kill


def test_a_forked_child_does_not_take_its_parents_worker():
    prestart()
    ahead = isolated._spare[1].pid
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: report what it would take, then leave without clean-up
        os.write(w, b"took" if isolated._take_spare() is not None else b"none")
        os._exit(0)
    os.close(w)
    got = os.read(r, 16)
    os.waitpid(pid, 0)
    assert got == b"none"
    assert isolated._spare is not None and isolated._spare[1].pid == ahead
    mine = isolated._take_spare()
    assert mine.pid == ahead  # still the parent's
    mine.kill()
    mine.wait()


def test_a_worker_started_ahead_and_never_used_ends_with_its_starter():
    code = ("import taskgames.kb.isolated as i; i.prestart(); "
            "print(i._spare[1].pid, flush=True)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=60)
    pid = int(out.stdout.split()[0])
    deadline = time.monotonic() + 10
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(pid)
