"""A real uvicorn game server on 127.0.0.1 with a random free port, per test."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
import uvicorn

from taskgames.web.server import bind_socket, create_app, uvicorn_server


@dataclass
class LiveServer:
    url: str
    ws_url: str
    store: Path
    app: object
    server: uvicorn.Server

    @property
    def game(self):
        return self.app.state.server

    def status(self) -> dict:
        return self.game.status()


@pytest.fixture
def start_server(tmp_path):
    """``start_server(**settings) -> LiveServer``; every server is stopped after the test."""
    servers: list[tuple[uvicorn.Server, threading.Thread]] = []

    def start(**settings) -> LiveServer:
        store = tmp_path / f"episodes{len(servers)}"
        settings = {"n_trials": 2, "seed": 0, **settings}
        app = create_app(store=str(store), **settings)
        sock = bind_socket("127.0.0.1", 0)
        port = sock.getsockname()[1]
        server = uvicorn_server(app, log_level="warning")
        th = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
        th.start()
        deadline = time.monotonic() + 30
        while not server.started:
            if time.monotonic() > deadline or not th.is_alive():
                raise RuntimeError("the game server did not start")
            time.sleep(0.02)
        servers.append((server, th))
        return LiveServer(f"http://127.0.0.1:{port}", f"ws://127.0.0.1:{port}/ws", store, app,
                          server)

    yield start
    for server, _ in servers:
        server.should_exit = True
    for _, th in servers:
        th.join(60)
