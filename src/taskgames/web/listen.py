"""Where the game server listens: its socket, uvicorn with the server's limits, three.js.

The socket has a bounded send buffer (slow readers are found), uvicorn gets the WebSocket
size limit and the request-header deadline of :mod:`taskgames.web.guard`.
"""

from __future__ import annotations

import socket
from pathlib import Path

from fastapi import FastAPI

from taskgames.web.guard import MAX_HEADER_BYTES, HeaderDeadlineProtocol
from taskgames.web.protocol import MAX_MESSAGE_BYTES

WS_MAX_SIZE = 4 * MAX_MESSAGE_BYTES
"""uvicorn closes a connection (1009) whose message is larger; between MAX_MESSAGE_BYTES and
this the game answers with an error instead."""


SEND_BUFFER = 64 * 1024
"""SO_SNDBUF of the listening socket (accepted sockets inherit it on Linux). A fixed kernel send
buffer bounds what a client that never reads can pile up (the kernel would otherwise grow it to
megabytes) so the send timeout finds it within seconds; 64 KiB still carries the 30 Hz stream
over a 100 ms round trip many times over."""


def bind_socket(host: str = "127.0.0.1", port: int = 0) -> socket.socket:
    """A listening TCP socket for the game server with the bounded send buffer and no Nagle
    delay on the connections it accepts.
    """
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    # proto IPPROTO_TCP, not 0: asyncio sets TCP_NODELAY only on sockets whose proto says TCP,
    # and accepted sockets take the listener's. Without it Nagle held each small frame until
    # the client's next message carried the ACK (a frame waited up to one input period, 33 ms
    # at 30 Hz: end-to-end p95 71 ms instead of ~45). TCP_NODELAY on the listener too: Linux
    # copies it to the accepted sockets.
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise ValueError(f"cannot listen on {host}:{port} ({exc.strerror}); choose another "
                         "--port or stop what uses it") from exc
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def find_three() -> Path | None:
    """The folder holding three.module.js: the copy a wheel carries (static/vendor/three,
    put there by setup.py at build time), else node_modules/three/build from ``npm ci`` in
    the checkout the package runs from (an editable install). Never the working folder's:
    whatever lies there would be sent to every player as three.js.
    """
    here = Path(__file__).resolve()
    packaged = here.parent / "static" / "vendor" / "three"
    for cand in [packaged, *(parent / "node_modules" / "three" / "build"
                             for parent in here.parents)]:
        if (cand / "three.module.js").is_file() and (cand / "three.core.js").is_file():
            return cand
    return None


def uvicorn_server(app: FastAPI, *, log_level: str = "info"):
    """A ``uvicorn.Server`` for ``app`` with the WebSocket size limit; run it on
    :func:`bind_socket`'s socket with ``server.run(sockets=[sock])``.
    """
    import uvicorn

    # Ctrl-C closes the players' connections (their trials are stored abandoned) and waits
    # at most 30 s for the episodes to be written.
    # HeaderDeadlineProtocol is uvicorn's h11 protocol with the request deadline it lacks.
    cfg = uvicorn.Config(app, ws_max_size=WS_MAX_SIZE, ws="websockets-sansio",
                         http=HeaderDeadlineProtocol,
                         h11_max_incomplete_event_size=MAX_HEADER_BYTES, log_level=log_level,
                         lifespan="on", timeout_graceful_shutdown=30)
    cfg.header_timeout = app.state.server.config.header_timeout
    return uvicorn.Server(cfg)
