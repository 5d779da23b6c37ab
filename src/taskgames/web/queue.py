"""The waiting line of the game server: arrivals beyond capacity wait their turn, in order.

A WebSocket that arrives while every place is taken (or while others already wait) joins the
line and is told its position (``{"type": "queued", "position": k, "waiting": n}``, again each
time it moves up); when a player leaves, the first in line is admitted and gets the usual
``welcome``. The line itself is bounded (``max_waiting``): beyond it an arrival is refused as
before (close code 1013). A waiting client that disconnects leaves the line; one that sends
more than a few messages while waiting is closed (nothing it sends is read before its turn).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from dataclasses import dataclass, field

from fastapi import WebSocket

MAX_WAITING_MESSAGES = 20
"""Messages a waiting client may send (pings of an impatient page) before it is closed."""


@dataclass(eq=False)
class _Waiter:
    ws: WebSocket
    address: str | None
    turn: asyncio.Event = field(default_factory=asyncio.Event)
    told: int = 0  # the last position sent (0: none yet)


class WaitingLine:
    """First come, first served admission to a bounded number of places.

    Parameters
    ----------
    free_places : callable
        ``free_places() -> int``: places not taken by playing connections now.
    max_waiting : int
        Most clients in line; :meth:`wait_turn` refuses (returns None) beyond it.
    """

    def __init__(self, free_places: Callable[[], int], max_waiting: int) -> None:
        self._free = free_places
        self.max_waiting = max_waiting
        self._line: list[_Waiter] = []
        self._reserved = 0  # admitted from the line, not yet counted as connections

    def __len__(self) -> int:
        return len(self._line)

    def count(self, address: str | None) -> int:
        """Clients from ``address`` waiting (for the per-address limit)."""
        return sum(1 for w in self._line if address is not None and w.address == address)

    def must_wait(self) -> bool:
        """Whether a new arrival has to join the line (no free place, or others before it)."""
        return bool(self._line) or self._free() - self._reserved <= 0

    def full(self) -> bool:
        """Whether the line is as long as it may be."""
        return len(self._line) >= self.max_waiting

    async def wait_turn(self, ws: WebSocket, address: str | None) -> bool:
        """Wait in line until a place is free.

        True when admitted, False when the client left (or broke the waiting rules) first.
        The caller must call :meth:`taken` once it has counted the admitted connection (and
        :meth:`release` too if it does not play after all).
        """
        me = _Waiter(ws, address)
        self._line.append(me)
        await self._tell_positions()
        self.admit()
        listen = asyncio.ensure_future(self._until_gone(ws))
        turn = asyncio.ensure_future(me.turn.wait())
        try:
            await asyncio.wait({listen, turn}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            listen.cancel()
            turn.cancel()
            with contextlib.suppress(BaseException):
                await listen
        if me.turn.is_set():
            return True
        self._line.remove(me)
        await self._tell_positions()
        return False

    def taken(self) -> None:
        """An admitted client is now counted among the connections."""
        self._reserved = max(0, self._reserved - 1)

    def release(self) -> None:
        """A place came free (a player left, or an admitted client did not play).

        Admits the next in line.
        """
        self.admit()

    def admit(self) -> None:
        """Admit as many clients from the front of the line as there are free places."""
        admitted = False
        while self._line and self._free() - self._reserved > 0:
            w = self._line.pop(0)
            self._reserved += 1
            w.turn.set()
            admitted = True
        if admitted and self._line:
            asyncio.ensure_future(self._tell_positions())

    async def _tell_positions(self) -> None:
        # Several of these run at once (an arrival, a departure, an admission), each awaiting
        # its sends: each position is taken from the line at the moment it is sent, and never
        # one behind what that waiter was last told, so a slower run cannot send a stale
        # (larger) position after a newer one (seen on a slow machine: 3, 1, 2).
        for w in list(self._line):
            if w not in self._line:
                continue
            pos, n = self._line.index(w) + 1, len(self._line)
            if w.told and pos > w.told:
                continue
            w.told = pos
            with contextlib.suppress(Exception):
                await asyncio.wait_for(
                    w.ws.send_json({"type": "queued", "position": pos, "waiting": n}), 2.0)

    @staticmethod
    async def _until_gone(ws: WebSocket) -> None:
        """Return when the client disconnects or sends too much while it waits."""
        for _ in range(MAX_WAITING_MESSAGES):
            msg = await ws.receive()
            if msg.get("type") == "websocket.disconnect":
                return
        with contextlib.suppress(Exception):
            await asyncio.wait_for(ws.close(code=1008, reason="messages while waiting"), 2.0)
