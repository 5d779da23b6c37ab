"""The game server's trials in Ray actors: ``taskgames play --ray ADDRESS|auto|local``.

The same front and the same pool as local workers (``web.pool``): each worker is a Ray actor
that reserves one CPU, placed by Ray on any node of the cluster, and runs the worker loop of
``web.worker`` on a TCP connection back to the front. The front listens for its actors on a
port of its own (loopback when the cluster is this one machine, else this node's address);
a connection is served only after it proved it holds the pool's random key (the HMAC
challenge of ``multiprocessing.connection``, both ways) within a few seconds, and says which
actor it is. Frames then go straight from the actor to the front over that socket: no Ray
object store, no polling. Episodes are written by the actors into the store, which must be on
storage every node sees at the same path (the actor checks before it starts).

Ray is imported here only, and this module only with ``--ray``: without it nothing imports
Ray (tests/web/test_ray_sessions.py checks ``sys.modules``).
"""

from __future__ import annotations

import contextlib
import gc
import logging
import os
import secrets
import socket
import struct
import threading
from concurrent.futures import Future
from multiprocessing.connection import Client, Connection, answer_challenge, deliver_challenge
from pathlib import Path

from taskgames.record.ray_collect import LOCAL, connect
from taskgames.web.pool import READY_TIMEOUT, WorkerPool

log = logging.getLogger(__name__)

GREETING_TIMEOUT = 10.0
"""Seconds a connection to the front's port has to prove the key and say who it is."""


class SessionHost:
    """The Ray actor (one CPU) that hosts trials; ``serve`` runs until the front says STOP."""

    def serve(self, address: tuple[str, int], key: bytes, index: int, store: str) -> None:
        """Check the shared store, connect to the front at ``address`` and serve trials."""
        from taskgames.web.worker import serve_channel

        if not Path(store).is_dir():
            raise FileNotFoundError(
                f"the store {store!r} is not visible on node {socket.gethostname()}: with --ray "
                "the store must be on storage that all nodes share, at the same path")
        conn = Client(tuple(address), authkey=key)
        # Frames are small and one way: without TCP_NODELAY Nagle holds each until the front's
        # next message brings the ACK (see web.listen.bind_socket).
        with socket.fromfd(conn.fileno(), socket.AF_INET, socket.SOCK_STREAM) as dup:
            dup.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn.send_bytes(str(index).encode())
        serve_channel(conn)


class _Channel:
    """The connection of an actor, once it has connected (until then calls wait for it)."""

    def __init__(self) -> None:
        self.future: Future = Future()

    def _conn(self) -> Connection:
        try:
            return self.future.result(READY_TIMEOUT)
        except Exception as exc:  # never connected: the pool sees a lost worker
            raise EOFError(str(exc)) from exc

    def recv_bytes(self) -> bytes:
        return self._conn().recv_bytes()

    def send_bytes(self, msg: bytes) -> None:
        self._conn().send_bytes(msg)

    def close(self) -> None:
        if self.future.done() and self.future.exception() is None:
            self.future.result().close()
        elif not self.future.done():
            self.future.set_exception(EOFError("closed before the actor connected"))


class _Listener:
    """The front's port for its actors: accepts, checks the key, hands each to its channel."""

    def __init__(self, host: str, key: bytes) -> None:
        self.key = key
        self.sock = socket.create_server((host, 0))
        self.address = self.sock.getsockname()[:2]
        self.waiting: dict[int, _Channel] = {}
        self._lock = threading.Lock()
        threading.Thread(target=self._accept, name="ray-sessions-accept", daemon=True).start()

    def expect(self, index: int) -> _Channel:
        ch = _Channel()
        with self._lock:
            self.waiting[index] = ch
        return ch

    def _accept(self) -> None:
        while True:
            try:
                s, _ = self.sock.accept()
            except OSError:
                return  # closed
            threading.Thread(target=self._greet, args=(s,), daemon=True).start()

    def _greet(self, s: socket.socket) -> None:
        # A deadline on every read: a peer that connects and says nothing must not hang here.
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO,
                     struct.pack("ll", int(GREETING_TIMEOUT), 0))
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn = Connection(s.detach())
        try:
            deliver_challenge(conn, self.key)
            answer_challenge(conn, self.key)
            index = int(conn.recv_bytes(16))
        except Exception as exc:  # wrong key, garbage, too slow: close and forget it
            log.warning("a connection to the trial workers' port was refused (%s)",
                        type(exc).__name__)
            conn.close()
            return
        with socket.fromfd(conn.fileno(), socket.AF_INET, socket.SOCK_STREAM) as dup:
            dup.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, struct.pack("ll", 0, 0))
        with self._lock:
            ch = self.waiting.pop(index, None)
        if ch is None or ch.future.done():
            conn.close()
            return
        ch.future.set_result(conn)

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.sock.close()


class ActorHandle:
    """A worker actor as the pool sees it."""

    def __init__(self, ray, actor, ref, channel: _Channel) -> None:
        self.ray, self.actor, self.ref, self.channel = ray, actor, ref, channel
        self.error: str | None = None
        self.watcher = threading.Thread(target=self._watch, daemon=True,
                                        name="ray-sessions-watch")
        self.watcher.start()

    def _watch(self) -> None:
        try:
            self.ray.get(self.ref)
        except Exception as exc:  # the actor died or its serve() raised (e.g. no store)
            cause = getattr(exc, "cause", None) or exc
            self.error = str(cause).strip().splitlines()[-1] if str(cause).strip() else \
                type(cause).__name__
        if not self.channel.future.done():
            self.channel.future.set_exception(EOFError(self.error or "the actor ended"))

    def describe(self) -> str:
        """How the actor ended."""
        return f"the Ray actor ended: {self.error}" if self.error else "the Ray actor ended"

    def release(self) -> None:
        """Drop the Ray objects, before ``ray.shutdown``: an actor handle or object ref freed
        after it makes Ray end the whole process ("the core worker has already been
        shutdown"), which a later garbage collection did in a test run.
        """
        self.watcher.join(10.0)
        self.actor = self.ref = None

    def stop(self, timeout: float) -> None:
        """Wait up to ``timeout`` s for the actor's serve() to return, then kill the actor."""
        if self.ref is None:
            return
        done, _ = self.ray.wait([self.ref], timeout=timeout)
        if not done:
            with contextlib.suppress(Exception):
                self.ray.kill(self.actor)


def ray_pool(address: str, workers: int, store: str) -> WorkerPool:
    """A :class:`WorkerPool` of ``workers`` actors (0: one per CPU of the cluster) on the Ray
    cluster at ``address`` (as ``collect --ray``: ``auto``, ``host:port``, ``local``).
    ``store`` is made absolute; every node must see it at that path.
    """
    try:
        import ray
    except ImportError as exc:
        raise RuntimeError("--ray needs Ray: pip install 'taskgames[ray]' on this machine and "
                           "on every node of the cluster") from exc
    store = str(Path(store).resolve())
    owned = connect(address, num_cpus=workers or os.cpu_count() or 1)
    try:
        n = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        nodes = [nd for nd in ray.nodes() if nd.get("Alive")]
        host = "127.0.0.1" if len(nodes) <= 1 or address == LOCAL else \
            ray.util.get_node_ip_address()
        key = secrets.token_bytes(32)
        listener = _Listener(host, key)
        actor_cls = ray.remote(num_cpus=1, max_restarts=0)(SessionHost)

        handles: list[ActorHandle] = []  # every one started, replaced ones too

        def start(index: int):
            channel = listener.expect(index)
            actor = actor_cls.options(name=None).remote()
            ref = actor.serve.remote(listener.address, key, index, store)
            handles.append(ActorHandle(ray, actor, ref, channel))
            return channel, handles[-1]

        pool = WorkerPool(start, n, what="Ray actor")
    except BaseException:
        with contextlib.suppress(NameError):
            listener.close()
            for h in handles:
                h.release()
            handles.clear()
            gc.collect()
        if owned:
            ray.shutdown()
        raise

    def close() -> None:
        listener.close()
        for h in handles:
            h.release()
        handles.clear()
        gc.collect()  # the refs the pool's links and trials still held go now, not later
        if owned:
            ray.shutdown()

    pool.on_close.append(close)
    log.info("trials in %d Ray actors; the front listens for them on %s:%d", n,
             *listener.address)
    return pool

