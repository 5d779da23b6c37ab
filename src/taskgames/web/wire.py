"""The messages between the game server's front and its trial workers (``web.pool``).

A message is bytes: one kind byte, the trial's number (uint32, little-endian) and a payload.
Frames travel as the very bytes ``protocol.pack_frame`` made (the front hands them to the
WebSocket as they are); control payloads are UTF-8 text or a pickle. Both ends are this
package's own processes (a local worker on a socket pair, or a Ray actor that proved it holds
the pool's key), never a player: nothing a client sends reaches a worker except through
:class:`~taskgames.web.connection.Connection`'s parsed and checked messages.
"""

from __future__ import annotations

import pickle
import struct

HEAD = struct.Struct("<BI")

# front -> worker
START = 1
"""Start a trial: pickle of the keyword arguments of ``LiveTrial`` that travel (game, trial...)."""
VELOCITY = 2
"""``PersonInput.set_velocity`` arguments (pickle)."""
TARGET = 3
"""``PersonInput.set_target`` arguments (pickle)."""
FINISH = 4
ABANDON = 5
"""Abandon the trial; the payload is the reason (text)."""
STORE_OK = 6
STORE_NO = 7
"""The front declines to store the episode; the payload says why (text)."""
STOP = 8
"""Abandon every trial, wait for their episodes, exit."""

# worker -> front
READY = 20
"""The worker is warm (pickle: ``{"pid": ..., "host": ...}``)."""
SCENE = 21
FRAME = 22
MAY_STORE = 23
"""May the episode be stored? The payload is its status (text); answered STORE_OK/STORE_NO."""
END = 24
"""The trial ended; pickle of its result dict."""

INPUT_KINDS = (VELOCITY, TARGET)


def pack(kind: int, trial: int, payload: bytes = b"") -> bytes:
    """One message: ``kind`` and ``trial`` ahead of ``payload``."""
    return HEAD.pack(kind, trial) + payload


def pack_obj(kind: int, trial: int, obj: object) -> bytes:
    """A message whose payload is ``obj`` pickled."""
    return pack(kind, trial, pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL))


def pack_text(kind: int, trial: int, text: str) -> bytes:
    """A message whose payload is ``text`` (UTF-8)."""
    return pack(kind, trial, text.encode())


def unpack(msg: bytes) -> tuple[int, int, memoryview]:
    """``(kind, trial, payload)`` of a message; the payload is a view, not a copy."""
    kind, trial = HEAD.unpack_from(msg)
    return kind, trial, memoryview(msg)[HEAD.size:]


def load(payload: memoryview) -> object:
    """The object a :func:`pack_obj` payload holds."""
    return pickle.loads(payload)


def text(payload: memoryview) -> str:
    """The text a :func:`pack_text` payload holds."""
    return bytes(payload).decode()
