"""Helpers of the game-server red-team tests: a real uvicorn server on a free port, raw HTTP
over a socket (so the Host header and the pace of the bytes are ours), and a check that the
server still serves a normal player afterwards."""

from __future__ import annotations

import asyncio
import json
import socket
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import websockets

from taskgames.sim.kitchen import CONTAINER_POS
from taskgames.web.protocol import unpack_frame
from taskgames.web.server import bind_socket, create_app, uvicorn_server

GRASP_POINT = CONTAINER_POS + np.array([0.0, 0.0, 0.045])


@dataclass
class Live:
    port: int
    store: Path
    app: object

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    @property
    def ws_url(self) -> str:
        return f"ws://127.0.0.1:{self.port}/ws"

    @property
    def game(self):
        return self.app.state.server

    def status(self) -> dict:
        return self.game.status()

    def episodes(self) -> list[Path]:
        """Episode folders in the store (what abandoned trials would take on disk)."""
        return [p for p in self.store.iterdir() if p.is_dir() and not p.name.startswith(".")]


class Servers:
    """Start real game servers (``start(**settings)``); all are stopped by :meth:`stop`."""

    def __init__(self, tmp_path: Path) -> None:
        self.tmp_path = tmp_path
        self._running: list[tuple[object, threading.Thread]] = []

    def start(self, **settings) -> Live:
        store = self.tmp_path / f"episodes{len(self._running)}"
        app = create_app(store=str(store), **{"n_trials": 2, "seed": 0, **settings})
        sock = bind_socket("127.0.0.1", 0)
        server = uvicorn_server(app, log_level="warning")
        th = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
        th.start()
        deadline = time.monotonic() + 30
        while not server.started:
            if time.monotonic() > deadline or not th.is_alive():
                raise RuntimeError("the game server did not start")
            time.sleep(0.02)
        self._running.append((server, th))
        return Live(sock.getsockname()[1], store, app)

    def stop(self) -> None:
        for server, _ in self._running:
            server.should_exit = True
        for _, th in self._running:
            th.join(60)


def raw_request(port: int, data: bytes, *, timeout: float = 10.0,
                source: str = "127.0.0.1") -> tuple[int | None, str]:
    """Send ``data`` as it is and read until the server closes: (status, body)."""
    with socket.create_connection(("127.0.0.1", port), timeout=timeout,
                                  source_address=(source, 0)) as s:
        s.sendall(data)
        chunks = []
        while chunk := s.recv(65536):
            chunks.append(chunk)
    text = b"".join(chunks).decode("latin-1")
    if not text.startswith("HTTP/"):
        return None, text
    head, _, body = text.partition("\r\n\r\n")
    return int(head.split()[1]), body


def get(port: int, path: str = "/", host: str | None = "127.0.0.1") -> tuple[int | None, str]:
    """A one-shot GET with the given Host header (None: no Host header, HTTP/1.0)."""
    if host is None:
        return raw_request(port, f"GET {path} HTTP/1.0\r\n\r\n".encode())
    return raw_request(port, f"GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n"
                             "\r\n".encode("latin-1"))


async def connect(srv: Live, *, host: str | None = None, origin: str | None = None,
                  source: str = "127.0.0.1", headers: dict | None = None):
    """A WebSocket to ``srv`` whose Host is ``host`` (the socket still goes to 127.0.0.1)."""
    sock = socket.create_connection(("127.0.0.1", srv.port), source_address=(source, 0))
    uri = f"ws://{host}/ws" if host else srv.ws_url
    return await websockets.connect(uri, sock=sock, origin=origin, open_timeout=10,
                                    additional_headers=headers)


async def recv_json(ws, pred, timeout: float = 30.0) -> dict:
    """Read messages (frames are skipped) until a JSON event satisfies ``pred``."""
    async with asyncio.timeout(timeout):
        while True:
            raw = await ws.recv()
            if isinstance(raw, str) and pred(msg := json.loads(raw)):
                return msg


async def closed(ws, timeout: float = 30.0) -> tuple[int, str, list[dict]]:
    """Read until the server closes: (code, reason, the JSON events seen)."""
    events = []
    async with asyncio.timeout(timeout):
        try:
            while True:
                raw = await ws.recv()
                if isinstance(raw, str):
                    events.append(json.loads(raw))
        except websockets.ConnectionClosed as exc:
            return exc.rcvd.code, exc.rcvd.reason, events


async def move_to(ws, pos, grip: float = 0.0, tol: float = 0.006, timeout: float = 60.0):
    """Send an absolute target and read frames until the hand is within ``tol`` of it."""
    await ws.send(json.dumps({"type": "target", "seq": 1, "pos": list(map(float, pos)),
                              "tilt": 0.0, "grip": grip}))
    async with asyncio.timeout(timeout):
        while True:
            raw = await ws.recv()
            if isinstance(raw, bytes):
                f = unpack_frame(raw)
                if np.linalg.norm(f["bodies"][0][:3] - pos) < tol and (
                        grip < 0.5 or f["flags"] & 1):
                    return f


async def grasp(ws) -> None:
    """Take hold of the container (what makes a trial worth storing)."""
    await move_to(ws, GRASP_POINT + [0.0, -0.17, 0.0])
    await move_to(ws, GRASP_POINT)
    await move_to(ws, GRASP_POINT, grip=1.0, tol=0.02)


async def play_normally(srv: Live) -> dict:
    """A normal player: welcome, consent, the trial, frames, a pong. Returns the welcome."""
    async with websockets.connect(srv.ws_url, open_timeout=10) as ws:
        welcome = await recv_json(ws, lambda m: m["type"] == "welcome")
        await ws.send(json.dumps({"type": "consent"}))
        await recv_json(ws, lambda m: m["type"] == "trial")
        async with asyncio.timeout(30):
            while not isinstance(await ws.recv(), bytes):
                pass
        await ws.send(json.dumps({"type": "ping", "t": 7.0}))
        pong = await recv_json(ws, lambda m: m["type"] == "pong")
        assert pong["t"] == 7.0
        return welcome


def assert_still_serves(srv: Live) -> None:
    """The page answers and a normal player can play: the hostile client changed nothing."""
    status, body = get(srv.port, "/", host=f"127.0.0.1:{srv.port}")
    assert status == 200 and '<script type="module" src="/static/game.js">' in body
    assert asyncio.run(play_normally(srv))["player"].startswith("web:")
