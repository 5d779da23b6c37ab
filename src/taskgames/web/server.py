"""The game server: a FastAPI app with the page, the three.js module and the game WebSocket.

``create_app(...)`` builds the app; ``serve(...)`` runs it under uvicorn with the WebSocket
message size limit set. One :class:`GameServer` holds the game, the episode store, the study
(``--study``, or the game as a one-game study for participants who arrive with an id) and the
connected players; each connection is a :class:`~taskgames.web.connection.Connection`; the
admin page is ``web.admin``. Trials run in threads here or in worker processes / Ray actors
(``--workers``, ``--ray``: ``web.trials``, ``web.pool``), which store their own episodes.
The guards against hostile clients (Host allowlist, per-address cap, request deadline, what
may be stored) are listed with their defaults in docs/web.md, "Limits and what is refused".
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
from collections import Counter
from pathlib import Path

import numpy as np
from fastapi import FastAPI, WebSocket
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from taskgames.games import get_game
from taskgames.record.study import Study
from taskgames.web.admin import add_admin_routes
from taskgames.web.config import ServerConfig, check_limits
from taskgames.web.connection import Connection
from taskgames.web.guard import (
    HostAllowlist,
    HostCheckMiddleware,
    address_key,
)
from taskgames.web.listen import (  # noqa: F401  (bind_socket, uvicorn_server: public here too)
    WS_MAX_SIZE,
    bind_socket,
    find_three,
    uvicorn_server,
)
from taskgames.web.protocol import CLOSE_POLICY, CLOSE_TRY_AGAIN
from taskgames.web.queue import WaitingLine
from taskgames.web.study_run import ParticipantError, StudyRun, public_info, validate_id
from taskgames.web.trials import TrialsAndEpisodes, open_store, start_pool

log = logging.getLogger(__name__)

STATIC = Path(__file__).parent / "static"
class GameServer(TrialsAndEpisodes):
    """The shared state of the app: config, game, store and the live connections."""

    def __init__(self, config: ServerConfig) -> None:
        if config.fps < 30 or config.fps > 120:
            raise ValueError(f"fps must be 30..120 frames per second, got {config.fps!r}")
        if config.n_trials is not None and config.n_trials < 1:
            raise ValueError(f"n_trials must be >= 1, got {config.n_trials!r}")
        check_limits(config)
        self.config = config
        self.hosts = HostAllowlist(config.public_hosts)
        first = config.study.games[0] if config.study is not None else None
        # A study's first game is the one the page names before the first trial.
        self.game = get_game(first.game, **first.params) if first else get_game(config.game)
        self.store = open_store(config.store)
        # --game: the game as a one-game study with defaults, for participants with an id.
        self.study: Study = config.study or Study.one_game(
            config.game, min(config.n_trials or len(self.game.conditions()), 500))
        self._study_run: StudyRun | None = None
        self._study_lock = threading.Lock()
        if config.study is not None:
            self.study_run()  # a bad plan file fails here, before anything listens
        self.withdrawing: set[str] = set()
        self._store_lock = threading.Lock()
        self._rng = np.random.default_rng(config.seed)
        self.connections: set[Connection] = set()
        # Arrivals beyond max_players wait here for a place (issue 15) instead of a 1013.
        self.line = WaitingLine(lambda: config.max_players - len(self.connections),
                                config.max_waiting)
        self.episodes_saved = 0
        self.abandoned_stored: Counter[str] = Counter()
        self.not_stored = 0
        # Last: the workers are started (and warm) before anything listens; None: in-thread.
        self.pool = start_pool(config, str(self.store.path))

    def study_run(self) -> StudyRun:
        """The study's participants and plan (opened on first use in the --game form)."""
        with self._study_lock:
            if self._study_run is None:
                self._study_run = StudyRun(self.study, self.store.path)
            return self._study_run

    def public_study(self) -> dict:
        """``/api/study``: what the page shows before consent, and whether an id is needed."""
        study_mode = self.config.study is not None
        return {**public_info(self.study), "mode": "study" if study_mode else "game",
                "requires_id": study_mode}

    def participant_of(self, ws: WebSocket) -> tuple[str | None, str | None]:
        """``(pid, None)`` from the WebSocket's ``pid`` query parameter, or ``(None, why)``
        when it is refused; ``(None, None)`` for an anonymous visitor (--game form only).
        """
        given = ws.query_params.getlist("pid")
        if len(given) > 1:
            return None, "give one participant id (the link holds several)"
        if not given:
            if self.config.study is not None:
                names = ", ".join(f"?{p}=..." for p in self.study.participant_params)
                return None, (f"this study needs your participant id: open the link from the "
                              f"recruitment site (it ends in {names})")
            return None, None
        try:
            pid = validate_id(given[0])
        except ParticipantError as exc:
            return None, str(exc)
        if pid in self.withdrawing:
            return None, f"participant {pid!r} is being withdrawn"
        return pid, None

    async def end_sessions_of(self, pid: str, reason: str) -> None:
        """Close every connection of participant ``pid`` and wait until their trials are
        stored (abandoned) and booked.
        """
        while olds := [c for c in self.connections if c.pid == pid]:
            for c in olds:
                await c.close(CLOSE_POLICY, reason)
            for c in olds:
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(c.ended.wait(), 90.0)
                self.connections.discard(c)

    async def withdraw(self, pid: str) -> int:
        """Withdraw participant ``pid``: end their sessions, then remove every episode and
        record of theirs (``record.participants``); returns how many episodes went.
        """
        pid = validate_id(pid)
        self.withdrawing.add(pid)
        try:
            await self.end_sessions_of(pid, "withdrawn")
            return await asyncio.to_thread(self.study_run().withdraw, pid)
        finally:
            self.withdrawing.discard(pid)

    def sessions(self) -> list[dict]:
        """The live sessions for the admin page."""
        out = []
        for c in sorted(self.connections, key=lambda c: c.connected_at):
            live = c.live
            out.append({"player": c.player, "participant": c.pid, "state": c.state,
                        "trial": live.trial.index if live is not None else None,
                        "practice": bool(c._spec and c._spec.practice) if c.pid else False,
                        "connected": c.connected_at, "total": c.total_points})
        return out

    def next_session_seed(self) -> int:
        """A new session's seed, drawn from the server's generator (in [0, 2**31 - 1))."""
        return int(self._rng.integers(0, 2**31 - 1))

    def address_key(self, client_host: str | None) -> str | None:
        """The key ``client_host`` counts under in the per-address limits (:func:`address_key`)."""
        return address_key(client_host, limit_loopback=self.config.limit_loopback)

    def status(self) -> dict:
        """Counts for ``/status``.

        Game, players and their maximum, episodes saved, trials not stored and running.
        """
        return {"game": self.game.name, "players": len(self.connections),
                "max_players": self.config.max_players, "waiting": len(self.line),
                "episodes_saved": self.episodes_saved,
                "trials_not_stored": self.not_stored,
                "trials_running": sum(1 for c in self.connections if c.live is not None),
                "workers": self.pool.ready() if self.pool is not None else 0}

    async def shutdown(self) -> None:
        """Abandon every running trial (each is stored ``abandoned``) and close the players."""
        conns = list(self.connections)
        for c in conns:
            if c.live is not None:
                c.live.abandon("server shutdown")
        for c in conns:
            live = c.live
            if live is not None:
                await asyncio.to_thread(live.join, 30.0)
            await c.close(1001, "server shutdown")
        if self._study_run is not None:
            for c in conns:
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(c.ended.wait(), 30.0)
            self._study_run.close()
        if self.pool is not None:
            await asyncio.to_thread(self.pool.close)


def create_app(**settings) -> FastAPI:
    """The game app; keyword arguments are the fields of :class:`ServerConfig`.

    game : str, "pour-no-spill" or "pour-amount"
    store : str, episode store folder (created when missing)
    fps : float, frames streamed per second (30..120)
    n_trials : int or None, trials per player session (None: the game's full session)
    trial_time_limit : float, seconds after which a trial is abandoned
    max_players : int, connections served at once; more wait in line (web.queue)
    max_waiting : int, clients that may wait in line; more are refused (close code 1013)
    rate, burst, flood_close : messages per second allowed, burst size, and how many dropped
        messages close a flooding connection
    max_errors : bad messages tolerated before a connection is closed (1008)
    max_events, send_queue, send_timeout : bounds of the send side (JSON events queued,
        frames queued, seconds a send may take before the connection is closed)
    idle_timeout : seconds without a message before a connection is closed
    seed : int or None, seed of the session seeds (None: fresh entropy)
    public_hosts : names (besides localhost, 127.0.0.1, ::1) the server answers to as Host
    max_per_address : WebSockets served at once per client address (IPv6: per /64)
    limit_loopback : apply the per-address limits to 127.0.0.1/::1 clients too
    consent_timeout : seconds a new connection has to consent before it is closed
    abandoned_quota : abandoned trials stored per address; beyond it they are not stored
    min_free_bytes : free disk space kept under the store; no trial is stored below it
    header_timeout : seconds a client has to send a complete request (see guard.py)
    study : record.study.Study or None, the study served (None: ``game`` as a one-game study
        for visitors with a participant id, anonymous sessions for the others)
    admin_token : str or None, the token of /admin (None: the admin page is off)
    practice_time_limit : seconds a practice trial may last
    enrol_quota : new study participants one address may enrol per server run
    """
    server = GameServer(ServerConfig(**settings))

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        yield
        await server.shutdown()

    app = FastAPI(title="taskgames", lifespan=lifespan, docs_url=None, redoc_url=None,
                  openapi_url=None)
    app.state.server = server
    app.add_middleware(HostCheckMiddleware, allowlist=server.hosts)

    @app.get("/")
    async def index() -> FileResponse:
        return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-cache"})

    @app.get("/api/status")
    async def status() -> JSONResponse:
        return JSONResponse(server.status())

    @app.get("/api/study")
    async def study() -> JSONResponse:
        return JSONResponse(server.public_study(), headers={"Cache-Control": "no-cache"})

    add_admin_routes(app, server)

    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    three = find_three()
    if three is None:
        log.warning("three.js not found: run `npm ci` in the repository root (the page needs "
                    "node_modules/three/build/three.module.js)")
    else:
        app.mount("/vendor/three", StaticFiles(directory=three), name="three")

    @app.websocket("/ws")
    async def ws_endpoint(ws: WebSocket) -> None:
        # The Host was checked by HostCheckMiddleware before the handshake was accepted.
        await ws.accept()
        cfg = server.config
        address = server.address_key(ws.client.host if ws.client else None)
        refused = server.hosts.refuse_origin(ws.headers.get("origin"), ws.headers.get("host"))
        if refused:
            # Another web site must not play (and record) through a visitor's browser.
            await _refuse(ws, refused, CLOSE_POLICY, "cross-origin")
            return
        pid, why = server.participant_of(ws)
        if why is not None:
            await _refuse(ws, why, CLOSE_POLICY, "participant refused")
            return
        if pid is not None:
            # A reload (or a second tab): the older session ends first, its trial is stored
            # abandoned and given back, and this one resumes at the participant's next trial.
            await server.end_sessions_of(pid, "continued in another tab")
        same = sum(1 for c in server.connections if address is not None and c.address == address)
        same += server.line.count(address)
        if same >= cfg.max_per_address:
            await _refuse(ws, (f"{same} connections from {address} are open, the most one "
                               "address may hold; close another game tab and reload"),
                          CLOSE_POLICY, "too many connections from one address")
            return
        admitted = False
        if server.line.must_wait():
            if server.line.full():
                await _refuse(ws, f"the server is full ({cfg.max_players} players, "
                              f"{len(server.line)} waiting); try again later",
                              CLOSE_TRY_AGAIN, "server full")
                return
            # The waiting screen: the page shows its position until a place is free.
            if not await server.line.wait_turn(ws, address):
                return
            admitted = True
        # No await since the counts above (or the admission): no handshake can slip in between.
        try:
            conn = Connection(ws, config=server.config, game=server.game,
                              session_seed=server.next_session_seed(),
                              new_trial=server.new_trial, disk_full=server.disk_full,
                              on_not_stored=server.count_not_stored, address=address,
                              study=server.study_run() if pid is not None else None, pid=pid)
            server.connections.add(conn)
        except BaseException:
            if admitted:
                server.line.taken()
                server.line.release()
            raise
        if admitted:
            server.line.taken()
        log.info("%s connected from %s (%d players)", conn.player, address or "loopback",
                 len(server.connections))
        try:
            await conn.run()
        finally:
            server.connections.discard(conn)
            server.line.release()
            log.info("%s left (%d players)", conn.player, len(server.connections))

    return app


async def _refuse(ws: WebSocket, text: str, code: int, reason: str) -> None:
    """Tell a refused client why (an ``error`` event, then the close code and reason)."""
    with contextlib.suppress(Exception):
        await ws.send_json({"type": "error", "error": text})
        await asyncio.wait_for(ws.close(code=code, reason=reason), 2.0)


def serve(*, host: str = "127.0.0.1", port: int = 8000, log_level: str = "info",
          on_ready=None, **settings) -> None:
    """Run the game server until interrupted (the CLI's ``taskgames play``).

    ``on_ready(url)`` is called once the socket listens (the CLI prints the address).
    """
    # The address it listens on is allowed as Host, so the printed address works; the
    # operator chose it, and an IP literal cannot be rebound to another site by DNS.
    hosts = tuple(settings.pop("public_hosts", ())) + ((host,) if host else ())
    app = create_app(public_hosts=hosts, **settings)
    if app.state.server.pool is None:
        # The monitors' compiled kernels load now (~0.4 s of CPU), not in the first player's
        # trial (workers warm up themselves).
        from taskgames.record.contact_monitor import warm_up

        warm_up()
    sock = bind_socket(host, port)
    if on_ready is not None:
        h, p = sock.getsockname()[:2]
        on_ready(f"http://{'[' + h + ']' if ':' in h else h}:{p}/")
    uvicorn_server(app, log_level=log_level).run(sockets=[sock])
