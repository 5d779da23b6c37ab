"""The caller's side of a query worker: start it, hand it goals, enforce the time limit from
outside, and replace it when a goal kills it or outlasts its limit.

The limit inside the worker (call_with_time_limit/2) gives a clean ``timeout`` answer; the
deadline here (the limit plus ``GRACE`` seconds) is the one a goal cannot catch or outlast:
the worker is killed with SIGKILL and a new one starts loading at once.
"""

from __future__ import annotations

import atexit
import json
import logging
import os
import select
import signal
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from taskgames.kb import jail
from taskgames.kb.errors import QueryError

log = logging.getLogger(__name__)

_WORKER = Path(__file__).with_name("worker.py")
_HEAD = struct.Struct(">cI")
GRACE = 0.5
"""Seconds past a query's own limit before its worker is killed."""
START_TIMEOUT = 120.0
"""CPU seconds a new worker may take to load its facts, plus one second per 2 MB of facts
file (compiling 10,000 episodes' facts to .qlf the first time takes minutes)."""
START_WALL_FACTOR = 10.0
"""The wall-clock limit of a start, in multiples of its CPU budget: on a loaded machine a
worker compiling a large store's facts gets a fraction of a core (at a load average of 10 on
2 cores, 1,000 episodes' first load outlasted a wall-clock budget of the same size)."""

RowsFn = Callable[[str, str, str, float, float], list | None]

_spare: tuple[int, subprocess.Popen] | None = None
"""A worker process started ahead by :func:`prestart` (with the pid of its starter)."""


def _spawn() -> subprocess.Popen:
    # stderr is dropped unless debugging: a full pipe nobody reads would block the worker.
    err = None if log.isEnabledFor(logging.DEBUG) else subprocess.DEVNULL
    return subprocess.Popen([sys.executable, "-B", str(_WORKER)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=err, close_fds=True, cwd="/")


def prestart() -> None:
    """Start a worker process now for the next :class:`QueryWorker` of this process.

    A worker starts its interpreter and Prolog engine (about 0.3 s) before it reads which
    facts to load; a one-query command calls this first, so that this happens while it
    imports the knowledge base and checks the store. Nothing untrusted reaches the process
    before it is handed its facts; one that is never used is stopped when this one exits.
    """
    global _spare
    if _spare is None or _spare[1].poll() is not None:
        _spare = (os.getpid(), _spawn())


def _take_spare() -> subprocess.Popen | None:
    global _spare
    spare, _spare = _spare, None
    # A forked child (a process pool) must not take its parent's process.
    if spare is not None and spare[0] == os.getpid() and spare[1].poll() is None:
        return spare[1]
    return None


@atexit.register
def _stop_spare() -> None:
    proc = _take_spare()
    if proc is not None:
        proc.kill()
        proc.wait()


class _Gone(Exception):
    """The worker closed its pipe (it died)."""


class _Late(Exception):
    """The deadline passed."""


class QueryWorker:
    """One worker process holding one knowledge base.

    Parameters
    ----------
    facts : path
        The facts file (kept by the caller for the worker's lifetime: restarts load it again).
    module : str
        Name of the query module.
    rows : callable
        ``rows(function, obj, tl, begin, end) -> rows or None`` answers the worker's requests
        for particle values (served here, so the worker needs no data files).
    stack_mb, memory_mb : int
        Prolog stack limit per query, and address space on top of the loaded worker.
    compile_qlf : bool
        Load the facts file's quick-load form (compiled beside it on first use): for facts
        files that are loaded again and again (a store's cache).
    """

    def __init__(self, facts: str | Path, module: str, rows: RowsFn, *, stack_mb: int = 512,
                 memory_mb: int = 2048, compile_qlf: bool = False) -> None:
        self.facts = str(facts)
        self.compile_qlf = bool(compile_qlf)
        self.module = module
        self._rows = rows
        self._stack = stack_mb * 2**20
        self._memory = memory_mb * 2**20
        self.rules: list[tuple[str, str]] = []
        self.restarts = 0
        self.walls: dict[str, bool] = {}
        self._lock = threading.Lock()
        self._owner = os.getpid()
        self._proc: subprocess.Popen | None = None
        self._ready = False
        self._start()

    # --- process ------------------------------------------------------------------------------
    def _start(self) -> None:
        self._proc = _take_spare() or _spawn()
        self._ready = False
        self._send(b"I", {"facts": self.facts, "compile_qlf": self.compile_qlf,
                          "module": self.module,
                          "stack_bytes": self._stack, "memory_bytes": self._memory,
                          "rules": [list(r) for r in self.rules]})

    def _kill(self) -> None:
        p = self._proc
        self._proc = None
        # A forked child (a process pool) inherits this object: only its creator may stop
        # the worker.
        if p is None or os.getpid() != self._owner:
            return
        if p.poll() is None:
            p.send_signal(signal.SIGKILL)
        p.wait()
        for f in (p.stdin, p.stdout):
            if f is not None:
                f.close()

    def _restart(self) -> None:
        self._kill()
        self.restarts += 1
        self._start()

    def _ensure_ready(self) -> None:
        if self._ready:
            return
        try:
            try:
                size = os.path.getsize(self.facts)
            except OSError:
                size = 0
            tag, msg = self._wait_start(START_TIMEOUT + size / 2e6)
        except (_Gone, _Late) as exc:
            why = self._death()
            self._kill()
            raise QueryError("error", f"the query worker did not start ({why}); run with -v "
                                      "to see its messages") from exc
        if "error" in msg:  # a rule file that loaded before no longer does
            self._kill()
            raise QueryError(msg.get("kind", "error"), msg["error"])
        self.walls = msg.get("walls", {})
        if not self.walls.get("seccomp"):
            log.info("query worker %s runs without its seccomp filter", msg.get("pid"))
        self._ready = True

    def _wait_start(self, budget: float) -> tuple[bytes, Any]:
        """The worker's first frame, waiting while it works: until it has used ``budget``
        seconds of CPU (of wall time where /proc is not there), or ``START_WALL_FACTOR``
        times that of wall time (a worker that is stopped or waits on something).
        """
        fd = self._proc.stdout.fileno()
        t0 = time.monotonic()
        hard = t0 + START_WALL_FACTOR * budget
        while True:
            left = hard - time.monotonic()
            if select.select([fd], [], [], max(0.0, min(1.0, left)))[0]:
                return self._read(time.monotonic() + budget)  # the frame is on its way
            if self._proc.poll() is not None:
                raise _Gone()
            used = jail.cpu_seconds(self._proc.pid)
            if left <= 0 or (time.monotonic() - t0 if used is None else used) > budget:
                raise _Late()

    def close(self) -> None:
        """Ask the worker to exit (2 s grace), then kill it if it still runs; safe to call twice."""
        with self._lock:
            if self._proc is not None and self._proc.poll() is None:
                try:
                    self._send(b"X", {})
                    self._proc.wait(timeout=2)
                except (_Gone, subprocess.TimeoutExpired):
                    pass
            self._kill()

    def __del__(self) -> None:
        try:
            self._kill()
        except Exception:  # noqa: BLE001 (interpreter shutdown)
            pass

    @property
    def pid(self) -> int | None:
        """The worker process's id, or None before it has started."""
        return self._proc.pid if self._proc is not None else None

    # --- frames -------------------------------------------------------------------------------
    def _send(self, tag: bytes, msg: Any) -> None:
        data = json.dumps(msg).encode("utf-8")
        try:
            os.write(self._proc.stdin.fileno(), _HEAD.pack(tag, len(data)))
            view = memoryview(data)
            while view:
                view = view[os.write(self._proc.stdin.fileno(), view):]
        except (BrokenPipeError, OSError, AttributeError) as exc:
            raise _Gone() from exc

    def _exact(self, n: int, deadline: float) -> bytes:
        fd = self._proc.stdout.fileno()
        buf = bytearray()
        while len(buf) < n:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([fd], [], [], left)[0]:
                raise _Late()
            chunk = os.read(fd, min(n - len(buf), 1 << 22))
            if not chunk:
                raise _Gone()
            buf += chunk
        return bytes(buf)

    def _read(self, deadline: float, max_bytes: int = 1 << 31) -> tuple[bytes, Any]:
        tag, n = _HEAD.unpack(self._exact(_HEAD.size, deadline))
        if n > max_bytes:
            raise _Gone()
        return tag, json.loads(self._exact(n, deadline))

    def _death(self) -> str:
        p = self._proc
        if p is None:
            return "no process"
        try:
            code = p.wait(timeout=0.5)
        except subprocess.TimeoutExpired:
            return "no answer"
        if code < 0:
            return f"signal {signal.Signals(-code).name}"
        return f"exit status {code}"

    # --- requests -----------------------------------------------------------------------------
    def _call(self, tag: bytes, msg: dict, seconds: float, max_bytes: int) -> dict:
        """Send one request and wait for its answer, serving rows requests meanwhile."""
        if self._proc is None or self._proc.poll() is not None:
            log.warning("query worker gone (%s); starting a new one", self._death())
            self._restart()
        self._ensure_ready()
        deadline = time.monotonic() + seconds + GRACE
        jail.limit_cpu(self._proc.pid, seconds + GRACE)
        try:
            self._send(tag, msg)
            while True:
                t, reply = self._read(deadline, max_bytes)
                if t != b"R":
                    return reply
                self._send(b"D", self._serve_rows(reply))
        except _Late as exc:
            self._restart()
            raise QueryError("timeout", f"the query ran past its time limit of {seconds:g} s "
                                        "and was stopped; bind the timeline or the objects to "
                                        "narrow it, or raise the timeout") from exc
        except (_Gone, ValueError) as exc:
            why = self._death()
            self._restart()
            raise QueryError("crashed", f"the query stopped its worker process ({why}); the "
                                        "worker was replaced. A goal this deep, this large or "
                                        "this long-running is not supported: simplify it or "
                                        "narrow it") from exc

    def _serve_rows(self, req: Any) -> list | None:
        try:
            fn, obj, tl, b, e = req
            return self._rows(str(fn), str(obj), str(tl), float(b), float(e))
        except (TypeError, ValueError, KeyError):
            return None

    def query(self, goal: str, *, timeout: float, limit: int, max_chars: int,
              distinct: bool = False, refs: bool = False) -> dict:
        """The worker's JSON answer to a checked goal (see runner.pl ``tg_query/8``)."""
        with self._lock:
            return self._call(b"Q", {"goal": goal, "timeout": timeout, "limit": limit,
                                     "distinct": distinct, "refs": refs,
                                     "max_chars": max_chars},
                              timeout, max_chars + 4096)

    def load_rules(self, name: str, source: str) -> None:
        """Add rule-file text; kept so that a replaced worker loads it again."""
        with self._lock:
            out = self._call(b"L", {"name": name, "text": source}, 60.0, 1 << 20)
            if "error" in out:
                raise QueryError(out.get("kind", "rules"), out["error"])
            self.rules.append((name, source))
