"""The port the front opens for its Ray actors (``play --ray``, web.ray_sessions._Listener).

Anyone on the network can connect to it. A peer without the pool's key, one that sends
garbage and one that connects and says nothing are all dropped, and none of them delays the
actor that holds the key.
"""

from __future__ import annotations

import socket
import time
from multiprocessing import AuthenticationError
from multiprocessing.connection import Client

import pytest

from taskgames.web import ray_sessions
from taskgames.web.ray_sessions import _Listener


def test_peers_without_the_key_are_dropped_and_do_not_block_the_actor(monkeypatch):
    monkeypatch.setattr(ray_sessions, "GREETING_TIMEOUT", 2.0)
    key = b"k" * 32
    lis = _Listener("127.0.0.1", key)
    try:
        channel = lis.expect(0)
        silent = socket.create_connection(lis.address)  # connects and never says a word
        garbage = socket.create_connection(lis.address)
        garbage.sendall(b"\xff" * 4096)
        with pytest.raises((AuthenticationError, EOFError, ConnectionError)):
            Client(lis.address, authkey=b"wrong" * 8)
        t0 = time.monotonic()
        good = Client(lis.address, authkey=key)
        good.send_bytes(b"0")
        conn = channel.future.result(10)
        assert time.monotonic() - t0 < 5  # not held up by the silent peer
        good.send_bytes(b"hello")
        assert conn.recv_bytes() == b"hello"
        # The silent and the garbage peers are closed by the front, not left hanging.
        for s in (silent, garbage):
            assert _dropped(s)
        # A second connection claiming the same actor is not handed over.
        again = Client(lis.address, authkey=key)
        again.send_bytes(b"0")
        with pytest.raises((EOFError, ConnectionError)):
            again.recv_bytes()
        conn.close()
        good.close()
    finally:
        lis.close()



def _dropped(s: socket.socket) -> bool:
    """The peer's socket reads end-of-file (or a reset) within 10 s, rather than hanging."""
    s.settimeout(10)
    try:
        while s.recv(4096):
            pass
    except ConnectionError:
        pass
    return True
