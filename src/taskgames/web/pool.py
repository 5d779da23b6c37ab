"""The game server's trial workers: each trial plays in a worker process, not in the front.

The front (FastAPI/uvicorn, ``web.server``) keeps the WebSockets; a trial runs in one of
``workers`` processes (``taskgames play --workers N``, default one per core), each of which
runs any number of trials, one thread each, as the in-thread server does (``web.worker``).
A new trial goes to the worker with the fewest trials; capacity is still ``--max-players``
places, beyond which arrivals wait in line (``web.queue``). Per worker, two threads of the
front carry the messages (``web.wire``): a reader relays frames, scenes and results to the
connection and answers "may this episode be stored?" (the per-address quota and the disk
reserve stay in the front); a writer sends starts, inputs and ends. What it has to send is
bounded whatever a client does: one pending input per trial (only the newest key state or
target matters, as in ``PersonInput``), each control at most once per trial.

A worker that dies (killed, out of memory) ends its trials as ``failed`` ("the worker process
of this trial stopped"): the connection tells its player so and closes (1011), and a new
worker is started in its place; the other workers' players do not notice. Workers are started
and warmed before the server listens, and stopped at shutdown after their trials were
abandoned and stored. Local workers are started with the "spawn" context (no forked copies of
the front's threads and sockets); ``web.ray_sessions`` starts them as Ray actors instead.
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import threading
from collections import deque
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

from taskgames.web import wire

log = logging.getLogger(__name__)

CLOSE_SERVER_ERROR = 1011
"""WebSocket close code of a session whose trial's worker stopped (RFC 6455: internal error)."""
READY_TIMEOUT = 180.0
"""Seconds a new worker may take to import, warm up and say READY."""


class PoolUnavailable(RuntimeError):
    """No worker can take a trial now (every one of them is being replaced)."""


class RemoteSource:
    """``live.source`` of a trial in a worker: forwards the player's inputs."""

    def __init__(self, trial: RemoteTrial) -> None:
        self._trial = trial

    def set_velocity(self, move, tilt_rate: float, grip: float, seq: int,
                     yaw: float | None = None) -> None:
        """Key state, as ``PersonInput.set_velocity`` (sent to the worker, newest wins)."""
        self._trial._input(wire.VELOCITY, ([float(v) for v in move], tilt_rate, grip, seq, yaw))

    def set_target(self, pos, tilt: float, grip: float, seq: int,
                   yaw: float | None = None) -> None:
        """An absolute target, as ``PersonInput.set_target`` (newest wins)."""
        self._trial._input(wire.TARGET, ([float(v) for v in pos], tilt, grip, seq, yaw))


class RemoteTrial:
    """A trial playing in a worker, with the interface of ``LiveTrial`` the connection uses.

    ``on_scene``, ``on_frame`` and ``on_end`` are called from the front's reader threads,
    ``reserve(status) -> None`` (raises ``NotStored``) when the worker asks to store.
    """

    def __init__(self, link: _Link, tid: int, spec: dict, *, reserve: Callable,
                 on_scene: Callable, on_frame: Callable, on_end: Callable) -> None:
        self.link, self.tid, self._spec = link, tid, spec
        self.game, self.trial, self.player = spec["game"], spec["trial"], spec["player"]
        self.time_limit = spec["time_limit"]
        self.reserve, self.on_scene, self.on_frame, self._on_end = (reserve, on_scene,
                                                                     on_frame, on_end)
        self.source = RemoteSource(self)
        self._done = threading.Event()
        self._sent: set[int] = set()

    def start(self) -> None:
        """Start the trial in its worker."""
        self.link.control(wire.pack_obj(wire.START, self.tid, self._spec))

    def finish(self) -> None:
        """End the trial as the player asked (sent once)."""
        self._once(wire.FINISH, b"")

    def abandon(self, reason: str) -> None:
        """End the trial as abandoned (sent once)."""
        self._once(wire.ABANDON, reason.encode())

    def _once(self, kind: int, payload: bytes) -> None:
        if kind not in self._sent and not self._done.is_set():
            self._sent.add(kind)
            self.link.control(wire.pack(kind, self.tid, payload))

    def _input(self, kind: int, args: tuple) -> None:
        self.link.input(self.tid, wire.pack_obj(kind, self.tid, args))

    def join(self, timeout: float | None = None) -> bool:
        """Wait up to ``timeout`` s for the trial's end to be handled; True when it was."""
        return self._done.wait(timeout)

    @property
    def alive(self) -> bool:
        """Whether the trial still runs."""
        return not self._done.is_set()

    def ended(self, result: dict) -> None:
        """The trial ended (its result, or the crash's): tell the connection, once."""
        if self._done.is_set():
            return
        try:
            self._on_end(result)
        finally:
            self._done.set()


class _Link:
    """The front's end of one worker: its channel, reader and writer threads, its trials."""

    def __init__(self, pool: WorkerPool, index: int, conn, handle) -> None:
        self.pool, self.index, self.conn, self.handle = pool, index, conn, handle
        self.ready = threading.Event()
        self.dead = False
        self.info: dict = {}
        self.trials: dict[int, RemoteTrial] = {}
        self._controls: deque[bytes] = deque()
        self._inputs: dict[int, bytes] = {}
        self._cond = threading.Condition()
        self._next = 0
        for fn in (self._read, self._write):
            threading.Thread(target=fn, name=f"pool-{fn.__name__[1:]}-{index}",
                             daemon=True).start()

    def new_tid(self) -> int:
        self._next += 1
        return self._next

    # --- sending: bounded whatever the clients do ----------------------------------------
    def control(self, msg: bytes) -> None:
        with self._cond:
            self._controls.append(msg)
            self._cond.notify()

    def input(self, tid: int, msg: bytes) -> None:
        with self._cond:
            self._inputs[tid] = msg  # newest wins: at most one pending input per trial
            self._cond.notify()

    def pending(self) -> int:
        """Messages waiting to be sent (for the tests of the bound)."""
        with self._cond:
            return len(self._controls) + len(self._inputs)

    def _write(self) -> None:
        while True:
            with self._cond:
                while not (self._controls or self._inputs or self.dead):
                    self._cond.wait()
                if self.dead:
                    return
                batch = list(self._controls)
                self._controls.clear()
                batch += self._inputs.values()
                self._inputs.clear()
            try:
                for msg in batch:
                    self.conn.send_bytes(msg)
            except (OSError, EOFError):
                return  # the reader sees the channel close and reports the worker lost

    # --- receiving ------------------------------------------------------------------------
    def _read(self) -> None:
        try:
            while True:
                kind, tid, payload = wire.unpack(self.conn.recv_bytes())
                if kind == wire.FRAME:
                    t = self.trials.get(tid)
                    if t is not None:
                        t.on_frame(bytes(payload))
                elif kind == wire.SCENE:
                    t = self.trials.get(tid)
                    if t is not None:
                        t.on_scene(wire.load(payload))
                elif kind == wire.MAY_STORE:
                    self._answer(tid, wire.text(payload))
                elif kind == wire.END:
                    t = self.trials.pop(tid, None)
                    if t is not None:
                        self.pool.deliver(t, wire.load(payload))
                elif kind == wire.READY:
                    self.info = wire.load(payload)
                    self.ready.set()
        except (EOFError, OSError):
            pass
        except Exception:  # a broken message from our own worker: treat it as lost
            log.exception("worker %d sent a message the front cannot read", self.index)
        self.pool.lost(self)

    def _answer(self, tid: int, status: str) -> None:
        from taskgames.web.live import NotStored

        t = self.trials.get(tid)
        try:
            if t is None:
                raise NotStored("the trial is no longer known to the server")
            t.reserve(status)
        except NotStored as exc:
            self.control(wire.pack_text(wire.STORE_NO, tid, str(exc)))
        except Exception as exc:  # never leave a worker waiting for an answer
            log.exception("deciding whether to store a trial failed")
            self.control(wire.pack_text(wire.STORE_NO, tid, f"the server failed: {exc}"))
        else:
            self.control(wire.pack(wire.STORE_OK, tid))

    def close(self) -> None:
        with self._cond:
            self.dead = True
            self._cond.notify()
        with contextlib.suppress(OSError):
            self.conn.close()


class WorkerPool:
    """``n`` workers made by ``start(index) -> (channel, handle)`` (``worker.local_starter``).

    Parameters
    ----------
    start : callable
        Starts worker ``index`` and returns its duplex channel and a handle with
        ``describe() -> str`` and ``stop(timeout)``.
    n : int
        Number of workers (>= 1).
    what : str
        What a worker is, for messages ("worker process", "Ray actor").
    """

    def __init__(self, start: Callable[[int], tuple], n: int, *,
                 what: str = "worker process") -> None:
        if n < 1:
            raise ValueError(f"a pool needs at least 1 worker, got {n!r}")
        self._start, self.n, self.what = start, n, what
        self.executor = ThreadPoolExecutor(max_workers=4, thread_name_prefix="pool-end")
        self._lock = threading.Lock()
        self.links: list[_Link | None] = [None] * n
        self.closing = False
        self._started = False  # a worker lost while the pool starts fails the start
        self.replaced = 0
        self.on_close: list[Callable[[], None]] = []
        """Called after the workers stopped (e.g. the Ray connection is shut down)."""
        try:
            for i in range(n):  # all start at once; their imports and warm-ups overlap
                self.links[i] = self._launch(i)
            for link in self.links:
                self._wait_ready(link)
        except BaseException:
            self.close(timeout=5.0)
            raise
        # multiprocessing terminates daemonic workers at interpreter exit; a pool its owner
        # never closed must not take that for a crash and start new ones. Registered after
        # the workers started (so after multiprocessing's own hook), it runs before that hook.
        atexit.register(self._exiting)
        self._started = True

    def _exiting(self) -> None:
        with self._lock:
            self.closing = True

    def _launch(self, index: int) -> _Link:
        conn, handle = self._start(index)
        return _Link(self, index, conn, handle)

    def _wait_ready(self, link: _Link) -> None:
        if not link.ready.wait(READY_TIMEOUT) or link.dead:
            why = link.handle.describe() if link.dead else f"no answer in {READY_TIMEOUT:g} s"
            raise RuntimeError(f"{self.what} {link.index} did not start ({why}); see its log "
                               "lines above, or run with --workers 0 (trials in the server "
                               "process)")

    def ready(self) -> int:
        """Workers that can take a trial now."""
        with self._lock:
            return sum(1 for ln in self.links if ln is not None and not ln.dead)

    def trial(self, *, reserve: Callable, on_scene: Callable, on_frame: Callable,
              on_end: Callable, **spec) -> RemoteTrial:
        """A trial on the least busy worker (``spec``: the keyword arguments of LiveTrial
        that travel, and ``store``); call ``start()`` on it. Raises PoolUnavailable.
        """
        with self._lock:
            alive = [ln for ln in self.links if ln is not None and not ln.dead]
            if not alive:
                raise PoolUnavailable(f"no {self.what} is ready (they are being restarted); "
                                      "try again in a few seconds")
            link = min(alive, key=lambda ln: len(ln.trials))
            t = RemoteTrial(link, link.new_tid(), spec, reserve=reserve, on_scene=on_scene,
                            on_frame=on_frame, on_end=on_end)
            link.trials[t.tid] = t
        return t

    def deliver(self, t: RemoteTrial, result: dict) -> None:
        """Hand ``t``'s result to its connection off the reader thread (the study's
        bookkeeping may take a while); in this thread once the pool is shut down.
        """
        try:
            self.executor.submit(t.ended, result)
        except RuntimeError:  # the executor is shut down: the pool is closing
            t.ended(result)

    def lost(self, link: _Link) -> None:
        """``link``'s worker is gone: fail its trials and start another in its place."""
        with self._lock:
            if link.dead:
                return
            link.dead = True
            trials = list(link.trials.values())
            link.trials.clear()
            closing = self.closing
        link.close()
        if closing:
            why = "the server is shutting down"
        else:
            why = link.handle.describe()
            log.error("%s %d stopped (%s); %d trials ended, starting another", self.what,
                      link.index, why, len(trials))
        for t in trials:
            self.deliver(t, {
                "status": "failed", "score": None, "episode_id": None, "stored": False,
                "reason": f"the {self.what} of this trial stopped ({why})",
                "not_stored": "not stored: the trial's worker stopped", "crashed": True})
        if not closing and self._started:
            threading.Thread(target=self._replace, args=(link.index,), daemon=True,
                             name=f"pool-replace-{link.index}").start()

    def _replace(self, index: int) -> None:
        try:
            link = self._launch(index)
            self._wait_ready(link)
        except Exception:
            log.exception("%s %d could not be replaced", self.what, index)
            return
        with self._lock:
            if self.closing:
                link.control(wire.pack(wire.STOP, 0))
                link.handle.stop(5.0)
                link.close()
                return
            self.links[index] = link
            self.replaced += 1
        log.info("%s %d replaced (pid %s)", self.what, index, link.info.get("pid"))

    def close(self, timeout: float = 30.0) -> None:
        """Stop every worker (their trials are abandoned and stored first) and wait."""
        atexit.unregister(self._exiting)
        with self._lock:
            self.closing = True
            links = [ln for ln in self.links if ln is not None]
        for ln in links:
            if not ln.dead:
                ln.control(wire.pack(wire.STOP, 0))
        for ln in links:
            ln.handle.stop(timeout)
            ln.close()
        self.executor.shutdown(wait=True)
        for fn in self.on_close:
            try:
                fn()
            except Exception:  # one failing clean-up must not skip the others
                log.exception("closing the pool")
