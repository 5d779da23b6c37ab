"""A query worker process: one knowledge base loaded, untrusted goals run here, never in the
caller (started and watched by kb/isolated.py).

Run as a script (``python worker.py``), not as ``-m taskgames.kb.worker``, so that it imports
only the engine and the jail. Frames on the pipes: one tag byte, a 4-byte big-endian length,
then UTF-8 JSON.

From the parent: ``I`` init {facts, compile_qlf, module, stack_bytes, memory_bytes, rules:
[[name, text]]}, ``L`` rules {name, text}, ``Q`` query {goal, timeout, limit, distinct, refs,
max_chars},
``D`` rows (the answer to an ``R``), ``X`` exit. To the parent: ``A`` an answer (JSON),
``R`` a request for
particle rows [function, object, timeline, begin, end] while a query runs.
"""

from __future__ import annotations

import json
import os
import struct
import sys

import jail
import prolog_engine as engine

_HEAD = struct.Struct(">cI")


class _Pipe:
    def __init__(self, fd_in: int, fd_out: int):
        self.fd_in, self.fd_out = fd_in, fd_out

    def read(self) -> tuple[bytes, object]:
        head = self._exact(_HEAD.size)
        tag, n = _HEAD.unpack(head)
        return tag, json.loads(self._exact(n).decode("utf-8"))

    def _exact(self, n: int) -> bytes:
        buf = bytearray()
        while len(buf) < n:
            chunk = os.read(self.fd_in, min(n - len(buf), 1 << 20))
            if not chunk:
                os._exit(0)  # the parent went away (see the exit frame below)
            buf += chunk
        return bytes(buf)

    def send(self, tag: bytes, payload: str | bytes) -> None:
        data = payload.encode("utf-8") if isinstance(payload, str) else payload
        view = memoryview(_HEAD.pack(tag, len(data)) + data)
        while view:
            n = os.write(self.fd_out, view)
            view = view[n:]


def main() -> None:
    """Serve one knowledge base over the frames on stdin/stdout until an exit frame.

    Loads the facts and rules of the init frame, locks the process down (rlimits and a
    seccomp filter), answers ``ready`` and then one answer frame per query (``Q``) or rule
    load (``L``); ``X`` ends it. Requests for particle rows go back to the parent (``R``).
    """
    # The protocol gets private descriptors; fds 0 and 1 point at /dev/null, so nothing that
    # Prolog or a library prints can corrupt a frame.
    pipe = _Pipe(os.dup(0), os.dup(1))
    null = os.open(os.devnull, os.O_RDWR)
    os.dup2(null, 0)
    os.dup2(null, 1)
    sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (for the life of the process)

    engine.prolog()  # before the init frame: a worker started ahead gets this done early
    tag, init = pipe.read()
    if tag != b"I":
        raise SystemExit(f"query worker: expected an init frame, got {tag!r}")
    module = init["module"]
    engine.set_stack_limit(init["stack_bytes"])
    engine.load_facts(init["facts"], module, compile_qlf=init.get("compile_qlf", False))
    for name, source in init["rules"]:
        out = json.loads(engine.load_rules(name, source, module))
        if "error" in out:
            pipe.send(b"A", json.dumps(out))
            return

    def rows(fn: str, obj: str, tl: str, b: float, e: float):
        pipe.send(b"R", json.dumps([fn, obj, tl, b, e]))
        t, data = pipe.read()
        return data if t == b"D" else None

    engine.set_rows_provider(rows)
    walls = jail.lock_down(init["memory_bytes"])
    pipe.send(b"A", json.dumps({"ready": True, "pid": os.getpid(), "walls": walls}))
    while True:
        tag, msg = pipe.read()
        if tag == b"Q":
            reply = engine.guarded(engine.run_query, msg["goal"], module, msg["timeout"],
                                   msg["limit"], msg["max_chars"], bool(msg.get("distinct")),
                                   bool(msg.get("refs")))
        elif tag == b"L":
            reply = engine.guarded(engine.load_rules, msg["name"], msg["text"], module)
        elif tag == b"X":
            # Without Python's and Prolog's clean-up at exit, which frees every clause one by
            # one (0.7 s over 1,000 episodes) and has nothing to save.
            os._exit(0)
        else:
            reply = json.dumps({"error": f"unknown frame {tag!r}", "kind": "error"})
        pipe.send(b"A", reply)


if __name__ == "__main__":
    main()
