"""Helpers of the web tests: waiting with a deadline and a headless WebSocket player."""

from __future__ import annotations

import asyncio
import json
import time

from taskgames.web.protocol import unpack_frame


def wait_until(pred, timeout: float = 60.0, what: str = "condition"):
    """Poll ``pred`` until it is truthy (returns its value) or fail after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        v = pred()
        if v:
            return v
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


class Player:
    """A headless player over a real WebSocket (the ``websockets`` client)."""

    def __init__(self, ws):
        self.ws = ws
        self.events: list[dict] = []
        self.frames = 0
        self.last = None
        self.seq = 0

    async def recv_until(self, pred, timeout: float = 60.0):
        """Read messages until ``pred(msg)`` holds for a JSON event or frame dict."""
        async with asyncio.timeout(timeout):
            while True:
                raw = await self.ws.recv()
                if isinstance(raw, bytes):
                    msg = unpack_frame(raw)
                    msg["type"] = "frame"
                    self.frames += 1
                    self.last = msg
                else:
                    msg = json.loads(raw)
                    self.events.append(msg)
                if pred(msg):
                    return msg

    async def send(self, msg: dict):
        await self.ws.send(json.dumps(msg))

    async def target(self, pos, tilt=0.0, grip=0.0):
        self.seq += 1
        await self.send({"type": "target", "seq": self.seq, "pos": list(pos), "tilt": tilt,
                         "grip": grip})
        return self.seq

    async def start(self):
        await self.recv_until(lambda m: m["type"] == "welcome")
        await self.send({"type": "consent"})
        return await self.recv_until(lambda m: m["type"] == "trial")

    async def frame_after(self, seq: int):
        """The first frame that shows input ``seq`` applied."""
        return await self.recv_until(lambda m: m["type"] == "frame" and m["seq"] >= seq)

    async def move_to(self, pos, tilt=0.0, grip=0.0, tol=0.006, timeout=60.0):
        """Send a target and read frames until the hand is within ``tol`` of it."""
        await self.target(pos, tilt, grip)
        return await self.recv_until(
            lambda m: m["type"] == "frame" and
            sum((a - b) ** 2 for a, b in zip(m["bodies"][0][:3], pos, strict=True)) ** 0.5
            < tol, timeout)


async def async_wait_until(pred, timeout: float = 60.0, what: str = "condition"):
    """``wait_until`` for coroutines: polls without blocking the event loop."""
    deadline = time.monotonic() + timeout
    while not (v := pred()):
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await asyncio.sleep(0.05)
    return v


class Pump:
    """Keep reading a player's messages in the background (a player that reads its frames)."""

    def __init__(self, player: Player) -> None:
        self.player = player
        self._stop = asyncio.Event()
        self._task = asyncio.create_task(player.recv_until(lambda m: self._stop.is_set(), 600))

    async def stop(self) -> None:
        self._stop.set()
        await self._task
