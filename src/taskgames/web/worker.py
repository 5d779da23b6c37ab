"""A trial worker of the game server: LiveTrials in their own process, driven by the front.

:func:`serve_channel` runs in a worker process (a local one of ``web.pool`` or a Ray actor of
``web.ray_sessions``) on a duplex ``multiprocessing.connection.Connection`` to the front. It
loads the monitors' compiled kernels first (``warm_up``), says READY, then plays the trials the
front starts, each in a thread as the in-thread server does (``web.live.LiveTrial``): same
loop, same recorder, same episode. The episode is written here, straight into the store
(``EpisodeStore.add``: a temporary folder renamed into place, safe with many writing
processes, as ``taskgames collect``'s workers do), after the front said it may be stored
(the front keeps the per-address quota and the disk reserve). :func:`local_starter` starts
such processes on this machine for the pool.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import signal
import socket
import threading
from collections.abc import Callable
from pathlib import Path

from taskgames.web import wire
from taskgames.web.live import LiveTrial, NotStored

log = logging.getLogger(__name__)

STORE_ANSWER_TIMEOUT = 30.0
"""Seconds a finished trial waits for the front's answer before it is not stored."""


class _Reply:
    """The front's answer to one MAY_STORE, waited for by the trial thread."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.refused: str | None = None


class Worker:
    """The worker end of one channel: its trials and the store they write into.

    Parameters
    ----------
    conn : multiprocessing.connection.Connection
        Duplex channel to the front (``send_bytes``/``recv_bytes``).
    """

    def __init__(self, conn) -> None:
        self.conn = conn
        self._send_lock = threading.Lock()
        self.trials: dict[int, LiveTrial] = {}
        self._replies: dict[int, _Reply] = {}
        self._stores: dict[str, object] = {}
        self._closed = False

    def send(self, msg: bytes) -> None:
        """Send one message (from any thread); a lost front is noticed by the reader."""
        with self._send_lock:
            if self._closed:
                return
            try:
                self.conn.send_bytes(msg)
            except OSError:
                self._closed = True

    def _store(self, path: str):
        from taskgames.record.store import EpisodeStore

        if path not in self._stores:
            if not Path(path).is_dir():
                raise NotStored(f"the store {path!r} is not visible on {socket.gethostname()}: "
                                "the store must be on storage all workers share, at the same "
                                "path")
            self._stores[path] = EpisodeStore.open(path)
        return self._stores[path]

    def _saver(self, tid: int, store: str):
        def save(meta, world, contacts, inputs) -> str:
            reply = self._replies[tid] = _Reply()
            self.send(wire.pack_text(wire.MAY_STORE, tid, str(meta.get("status"))))
            if not reply.event.wait(STORE_ANSWER_TIMEOUT) or self._closed:
                raise NotStored("the game server did not answer")
            if reply.refused is not None:
                raise NotStored(reply.refused)
            return self._store(store).add(meta, world, contacts, inputs)
        return save

    def _start(self, tid: int, spec: dict) -> None:
        store = spec.pop("store")

        def on_end(result: dict) -> None:
            self.send(wire.pack_obj(wire.END, tid, result))
            self.trials.pop(tid, None)
            self._replies.pop(tid, None)

        live = LiveTrial(**spec, save=self._saver(tid, store),
                         on_scene=lambda s: self.send(wire.pack_obj(wire.SCENE, tid, s)),
                         on_frame=lambda f: self.send(wire.pack(wire.FRAME, tid, f)),
                         on_end=on_end)
        self.trials[tid] = live
        live.start()

    def handle(self, kind: int, tid: int, payload: memoryview) -> bool:
        """Act on one message from the front; False once it said STOP."""
        live = self.trials.get(tid)
        if kind == wire.START:
            self._start(tid, wire.load(payload))
        elif kind in wire.INPUT_KINDS:
            src = live.source if live is not None else None
            if src is not None:  # before the kitchen is set up key state is meaningless
                args = wire.load(payload)
                (src.set_velocity if kind == wire.VELOCITY else src.set_target)(*args)
        elif kind == wire.FINISH and live is not None:
            live.finish()
        elif kind == wire.ABANDON and live is not None:
            live.abandon(wire.text(payload))
        elif kind in (wire.STORE_OK, wire.STORE_NO):
            reply = self._replies.get(tid)
            if reply is not None:
                reply.refused = wire.text(payload) if kind == wire.STORE_NO else None
                reply.event.set()
        elif kind == wire.STOP:
            return False
        return True

    def stop_all(self, reason: str, timeout: float = 30.0) -> None:
        """Abandon every running trial (stored abandoned if the front still answers)."""
        trials = list(self.trials.values())
        for live in trials:
            live.abandon(reason)
        for live in trials:
            live.join(timeout)

    def serve(self) -> None:
        """Read the front's messages until STOP or until the front is gone."""
        reason = "server shutdown"
        try:
            while True:
                try:
                    msg = self.conn.recv_bytes()
                except (EOFError, OSError):
                    reason = "the game server went away"
                    self._closed = True
                    for r in list(self._replies.values()):
                        r.event.set()
                    break
                kind, tid, payload = wire.unpack(msg)
                if not self.handle(kind, tid, payload):
                    break
        finally:
            self.stop_all(reason)
            self._closed = True
            self.conn.close()


def serve_channel(conn) -> None:
    """Warm up, tell the front READY, and serve its trials on ``conn`` until told to STOP."""
    from taskgames.record.contact_monitor import warm_up

    warm_up()  # the compiled kernels load now, not in this worker's first trial
    w = Worker(conn)
    w.send(wire.pack_obj(wire.READY, 0, {"pid": os.getpid(), "host": socket.gethostname()}))
    w.serve()


def process_main(conn) -> None:
    """Entry point of a local worker process (started with the "spawn" context)."""
    # Ctrl-C reaches the whole process group: the front abandons and stores the trials.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    logging.basicConfig(level=logging.WARNING, format="worker %(process)d: %(message)s")
    serve_channel(conn)


class ProcessHandle:
    """A local worker process as the pool sees it (Ray actors have their own handle)."""

    def __init__(self, proc) -> None:
        self.proc = proc

    def describe(self) -> str:
        """How the worker ended, for the player's message and the log."""
        self.proc.join(1.0)
        code = self.proc.exitcode
        if code is None:
            return "its channel closed"
        return f"killed by signal {-code}" if code < 0 else f"exit code {code}"

    def stop(self, timeout: float) -> None:
        """Wait up to ``timeout`` s for the process to exit, then kill it."""
        self.proc.join(timeout)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(5.0)


def local_starter() -> Callable[[int], tuple]:
    """``start(index) -> (channel, handle)`` for worker processes on this machine."""
    ctx = mp.get_context("spawn")

    def start(index: int):
        front, back = ctx.Pipe(duplex=True)  # a socket pair: bytes both ways
        proc = ctx.Process(target=process_main, args=(back,), name=f"taskgames-worker-{index}",
                           daemon=True)
        proc.start()
        back.close()
        return front, ProcessHandle(proc)

    return start
