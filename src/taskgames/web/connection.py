"""One player's WebSocket connection: its session of trials, rate limit and bounded send queue.

A connection without a participant id is its own session with an anonymous player id and the
game's own trial order. One with a participant id (``study`` and ``pid`` given) plays that
participant's trials of the study from the store's plan (``web.study_run``): a reload resumes
at their next trial; a trial left unfinished is stored abandoned and played again.

Frames from the trial thread go into a queue of at most ``send_queue`` frames; when the browser
reads slower than frames come, the oldest are dropped (only the newest pose matters), and a
send that does not complete within ``send_timeout`` closes this connection (a client that never
reads). Bad messages get an ``error`` reply; too many of them, or a sustained flood, close this
connection only. A new connection must consent within ``consent_timeout`` (pings do not extend
it), so sockets that never play cannot hold player slots for the long ``idle_timeout`` of a
session.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import secrets
import time
from collections import deque
from typing import TYPE_CHECKING

from starlette.websockets import WebSocket, WebSocketDisconnect

from taskgames.games import Trial
from taskgames.record.plan import PlanError
from taskgames.web.guard import TokenBucket
from taskgames.web.live import LiveTrial
from taskgames.web.participant_flow import ParticipantFlow
from taskgames.web.pool import CLOSE_SERVER_ERROR, PoolUnavailable
from taskgames.web.protocol import (
    CLOSE_POLICY,
    CLOSE_TRY_AGAIN,
    ProtocolError,
    parse_message,
)
from taskgames.web.scorecard import explain
from taskgames.web.study_run import ParticipantError

if TYPE_CHECKING:
    from collections.abc import Callable

    from taskgames.games.base import Game
    from taskgames.record.study import TrialSpec
    from taskgames.web.config import ServerConfig
    from taskgames.web.study_run import StudyRun

log = logging.getLogger(__name__)


class Connection(ParticipantFlow):
    """A connected player: receive loop, send loop and the current trial."""

    def __init__(self, ws: WebSocket, *, config: ServerConfig, game: Game, session_seed: int,
                 new_trial: Callable[..., LiveTrial], disk_full: Callable[[], str | None],
                 on_not_stored: Callable[[], None], address: str | None = None,
                 study: StudyRun | None = None, pid: str | None = None) -> None:
        """A player on ``ws``, given what it uses of the server: its ``config``, the ``game``,
        a ``session_seed``, ``new_trial(game, trial, address=..., **LiveTrial's keywords)``
        (a LiveTrial, or a trial in a worker: ``GameServer.new_trial``), ``disk_full()`` (why
        nothing may be stored, or None) and
        ``on_not_stored()`` (counts a trial that was not stored); with ``study`` and a checked
        participant id ``pid`` it plays that participant's trials of the study.
        """
        self.cfg = config
        self.game = game
        self._new_trial, self._disk_full, self._on_not_stored = (new_trial, disk_full,
                                                                 on_not_stored)
        self.ws = ws
        self.address = address  # the per-address limits' key (None: not limited)
        self._consent_by = time.monotonic() + self.cfg.consent_timeout
        self.study = study if pid is not None else None
        self.pid = pid if self.study is not None else None
        self.anon_id = secrets.token_hex(6)
        self.player = f"web:{self.pid or self.anon_id}"
        self.session_seed = session_seed
        self.plan = ([] if self.study is not None else
                     game.trials(seed=self.session_seed, n_trials=self.cfg.n_trials))
        self.n_trials = self.study.n_trials if self.study is not None else len(self.plan)
        self._record = None  # the participant's record once they consented
        self._spec: TrialSpec | None = None
        self._break_until = 0.0
        self.total_points = 0
        self.ended = asyncio.Event()
        self.connected_at = time.time()
        self.state = "consent"  # consent -> playing -> scored -> ... -> done
        self.trial_index = 0
        self.live: LiveTrial | None = None
        self.results: list[dict] = []
        self._loop = asyncio.get_running_loop()
        self._frames: deque[bytes] = deque(maxlen=self.cfg.send_queue)
        self._events: deque[str] = deque()
        self._wake = asyncio.Event()
        self._closed = False
        self.close_code: int | None = None
        self.close_reason = "disconnected"
        self.errors = 0
        self.dropped_frames = 0
        self._bucket = TokenBucket(self.cfg.rate, self.cfg.burst)
        self._flood_dropped = 0
        self._last_rate_notice = 0.0

    # --- the two loops ----------------------------------------------------------------------
    async def run(self) -> None:
        """Serve the player until the connection ends (receive and send loops).

        Sets ``ended`` afterwards.
        """
        try:
            await self._run()
        finally:
            self.ended.set()

    async def _run(self) -> None:
        sender = asyncio.create_task(self._send_loop())
        self._receiver = asyncio.create_task(self._receive_loop())
        welcome = {"type": "welcome", "player": self.player,
                   "game": self.game.name, "title": self.game.title,
                   "instructions": list(self.game.instructions),
                   "n_trials": self.n_trials, "fps": self.cfg.fps,
                   "time_limit": self.cfg.trial_time_limit}
        finished = False
        if self.study is not None:
            try:
                info = await asyncio.to_thread(self.study.lookup, self.pid)
            except (ParticipantError, PlanError) as exc:
                await self._refuse_participant(exc)
                info = None
            if info is None:
                welcome = None
            else:
                self.total_points = info["total_points"]
                finished = info["finished"]
                welcome.update(participant=self.pid, study=self.study.public(),
                               consented=info["consented"], trials_done=info["trials_done"],
                               finished=finished, total=self.total_points)
        if welcome is not None:
            self.send_event(welcome)
        if finished:  # back after the end: the completion code again
            self.state = "starting"
            self._loop.create_task(self._study_done())
        try:
            with contextlib.suppress(asyncio.CancelledError):
                await self._receiver
        finally:
            self._closed = True
            self._wake.set()
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await sender
            await self._end_live(self.close_reason)

    async def _receive_loop(self) -> None:
        while not self._closed:
            # Before consent the deadline is absolute: messages (pings) do not extend it.
            waiting = self.state == "consent"
            limit = (min(self.cfg.idle_timeout, self._consent_by - time.monotonic()) if waiting
                     else self.cfg.idle_timeout)
            try:
                msg = await asyncio.wait_for(self.ws.receive(), max(limit, 0.0))
            except TimeoutError:
                if waiting:
                    await self.close(CLOSE_POLICY, f"no consent within "
                                                   f"{self.cfg.consent_timeout:g} s")
                else:
                    await self.close(CLOSE_POLICY, "idle for too long")
                return
            except (WebSocketDisconnect, RuntimeError):
                return
            if msg["type"] == "websocket.disconnect":
                if msg.get("code") == 1012:  # uvicorn going down (Ctrl-C)
                    self.close_reason = "server shutdown"
                return
            raw = msg.get("text")
            if raw is None:
                raw = msg.get("bytes") or b""
            if not self._bucket.take():
                self._flood_dropped += 1
                if self._flood_dropped > self.cfg.flood_close:
                    await self.close(CLOSE_POLICY, "message flood")
                    return
                now = time.monotonic()
                if now - self._last_rate_notice > 1.0:
                    self._last_rate_notice = now
                    self.send_event({"type": "error", "error": (
                        f"rate limit of {self.cfg.rate:g} messages/s exceeded; messages are "
                        "dropped")})
                continue
            try:
                m = parse_message(raw)
            except ProtocolError as exc:
                self.errors += 1
                self.send_event({"type": "error", "error": str(exc)})
                if self.errors > self.cfg.max_errors:
                    await self.close(CLOSE_POLICY, "too many bad messages")
                    return
                continue
            self._dispatch(m)

    async def _send_loop(self) -> None:
        while not self._closed:
            await self._wake.wait()
            self._wake.clear()
            while not self._closed and (self._events or self._frames):
                if self._events:
                    coro = self.ws.send_text(self._events.popleft())
                else:
                    coro = self.ws.send_bytes(self._frames.popleft())
                try:
                    await asyncio.wait_for(coro, self.cfg.send_timeout)
                except TimeoutError:
                    log.info("%s does not read its frames; closing", self.player)
                    self._loop.create_task(self.close(CLOSE_POLICY, "client does not read"))
                    return
                except Exception:  # the socket went away; the receive loop ends the session
                    return

    # --- queueing (event loop thread) -------------------------------------------------------
    def send_event(self, msg: dict) -> None:
        """Queue ``msg`` (JSON) for the player.

        A client that lets ``max_events`` pile up is closed instead.
        """
        if self._closed:
            return
        if len(self._events) >= self.cfg.max_events:
            self._loop.create_task(self.close(CLOSE_POLICY, "client does not read"))
            return
        self._events.append(json.dumps(msg, allow_nan=False))
        self._wake.set()

    def _push_frame(self, frame: bytes) -> None:
        if self._closed:
            return
        if len(self._frames) == self._frames.maxlen:
            self.dropped_frames += 1
        self._frames.append(frame)
        self._wake.set()

    async def close(self, code: int, reason: str) -> None:
        """Close the WebSocket once with ``code`` and ``reason`` (waiting 2 s at most).

        Stop receiving.
        """
        if self._closed:
            return
        self._closed = True
        self.close_code = code
        self.close_reason = reason
        self._wake.set()
        with contextlib.suppress(Exception):
            # A client that never reads cannot take a close frame either: do not wait for it.
            await asyncio.wait_for(self.ws.close(code=code, reason=reason), 2.0)
        receiver = getattr(self, "_receiver", None)
        if receiver is not None and receiver is not asyncio.current_task():
            receiver.cancel()

    # --- from the trial thread ----------------------------------------------------------------
    def _threadsafe(self, fn, *args) -> None:
        with contextlib.suppress(RuntimeError):  # the loop is gone at shutdown
            self._loop.call_soon_threadsafe(fn, *args)

    def _on_scene(self, live: LiveTrial, scene: dict) -> None:
        g = live.game
        cond = live.trial.condition
        spec = self._spec
        self._threadsafe(self.send_event, {
            "type": "trial", "index": live.trial.index, "n_trials": self.n_trials,
            "scene": scene, "target": g.target_amount(cond), "game": g.name,
            "title": g.title, "instructions": list(g.instructions),
            "practice": bool(spec and spec.practice),
            "container": cond.get("container", "mug"), "time_limit": live.time_limit})

    def _on_end(self, live: LiveTrial, result: dict) -> None:
        # In the trial thread: the study's bookkeeping is done before the connection can end
        # (``_end_live`` joins this thread), so a reload finds the trial released.
        counted = True
        spec = self._spec
        if self.study is not None and spec is not None:
            try:
                counted = self.study.trial_ended(self.pid, spec, result)
            except Exception:  # the plan file failed: the trial is played again
                log.exception("booking the trial of %s failed", self.pid)
                counted = False
        self._threadsafe(self._trial_ended, live, result, counted)

    def _trial_ended(self, live: LiveTrial, result: dict, counted: bool = True) -> None:
        if self.live is live:
            self.live = None
        if not result.get("stored"):
            self._on_not_stored()
        self.results.append(result)
        if result.get("crashed"):
            # The worker process of the trial died (web.pool): end the session, plainly.
            self.state = "done"
            self.send_event({"type": "error", "error": (
                f"{result.get('reason')}; this trial was not recorded. Reload the page to "
                "play again")})
            self._loop.create_task(self.close(CLOSE_SERVER_ERROR, "trial worker stopped"))
            return
        self.state = "scored"
        spec = self._spec
        practice = bool(spec and spec.practice)
        score = result.get("score") or {}
        if counted and result.get("status") == "complete" and not practice:
            self.total_points += int(score.get("points") or 0)
        extra = {"practice": practice, "counted": counted, "total": self.total_points,
                 "explain": explain(live.game.name, result.get("score"))}
        if self.study is None:
            self.trial_index = live.trial.index + 1
            last = self.trial_index >= len(self.plan)
        else:
            last = counted and spec is not None and spec.position + 1 >= self.n_trials
            pause = (self.study.break_before(self._record, spec.position + 1)
                     if counted and not last and spec is not None else 0.0)
            self._break_until = time.monotonic() + pause
            extra.update(break_s=pause, replay=not counted, position=live.trial.index)
        self.send_event({"type": "score", "trial": live.trial.index, **result, **extra,
                         "last": last})

    # --- messages -----------------------------------------------------------------------------
    def _dispatch(self, m: dict) -> None:
        kind = m["type"]
        if kind == "ping":
            self.send_event({"type": "pong", "t": m["t"], "server": time.monotonic()})
        elif kind == "consent":
            if self.state == "consent":
                if self.study is None:
                    self._start_trial()
                else:
                    self.state = "starting"
                    self._loop.create_task(self._study_begin())
        elif kind == "next":
            if self.state == "scored":
                wait = self._break_until - time.monotonic()
                if wait > 0:
                    self.send_event({"type": "error", "error": (
                        f"the break has {wait:.0f} s left; press Next when it is over")})
                elif self.study is None:
                    self._start_trial()
                else:
                    self.state = "starting"
                    self._loop.create_task(self._study_next())
        elif kind in ("input", "target"):
            src = self.live.source if self.live is not None else None
            if src is None:
                return  # between trials key state is meaningless
            if kind == "input":
                src.set_velocity(m["move"], m["tilt"], m["grip"], m["seq"], yaw=m["yaw"])
            else:
                src.set_target(m["pos"], m["tilt"], m["grip"], m["seq"], yaw=m["yaw"])
        elif kind == "finish":
            if self.live is not None:
                self.live.finish()

    def _start_trial(self) -> None:
        if self.trial_index >= len(self.plan):
            self.state = "done"
            self.send_event({"type": "done", "results": len(self.results)})
            return
        self._launch(self.game, self.plan[self.trial_index], self.cfg.trial_time_limit, None)

    def _launch(self, game: Game, trial: Trial, time_limit: float,
                meta_extra: dict | None) -> None:
        full = self._disk_full()
        if full is not None:
            # No trial could be stored: do not let the player play for nothing.
            log.warning("trial not started for %s: %s", self.player, full)
            self.send_event({"type": "error", "error": f"no trial can be recorded now: {full}"})
            self._loop.create_task(self.close(CLOSE_TRY_AGAIN, "server disk full"))
            return
        try:
            live = self._new_trial(game, trial, player=self.player, address=self.address,
                                   session_seed=self.session_seed,
                                   on_scene=lambda s: self._on_scene(live, s),
                                   on_frame=lambda f: self._threadsafe(self._push_frame, f),
                                   on_end=lambda r: self._on_end(live, r), fps=self.cfg.fps,
                                   time_limit=time_limit, meta_extra=meta_extra)
        except PoolUnavailable as exc:
            self.send_event({"type": "error", "error": str(exc)})
            self._loop.create_task(self.close(CLOSE_TRY_AGAIN, "no trial worker ready"))
            return
        self.state = "playing"
        self.live = live
        live.start()

    async def _end_live(self, reason: str) -> None:
        live = self.live
        if live is None:
            return
        live.abandon(reason)
        # The thread stores the abandoned episode; wait for it off the event loop.
        await asyncio.to_thread(live.join, 60.0)
