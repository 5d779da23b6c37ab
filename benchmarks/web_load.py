"""Load test of the game server: N bot players at once over the browser's WebSocket protocol.

Each bot is what a browser tab does, without the drawing: it opens ``/ws``, consents, waits
for its trial (or in line, when the server queues it), then plays a scripted pour with
``target`` messages at the page's input rate (approach the mug from the side, reach, close the
grip until the frames say it holds, lift, carry over the maker, tilt, untilt, put it back,
release, retreat, ``finish``), steering by the hand pose in the frames it receives. Everything
is bounded: at most ``--max-bots`` bots, each trial at most ``--seconds`` of wall time, loopback
only (the server is started here on 127.0.0.1 with a throw-away store).

Reported per N: end-to-end latency (a target sent -> the first frame showing it applied
arrives, decoded) p50/p95, frames per second received per bot, each session's simulation
speed (the real-time factor the server stamps into its frames: simulated over wall seconds
since the trial began; < 1 means slow motion), how many bots waited in the queue (and for how
long) and how many were refused. The load average of the machine is printed with each row.

    .venv/bin/python benchmarks/web_load.py [--bots 1 2 4 8] [--fps 30] [--seconds 40]
        [--max-players M] [--workers 0 2] [--ray auto|local|HOST:PORT]

``--workers 0 2`` starts one server of each kind and runs every N on both in turn: the
in-thread server is the reference beside the worker pool, under the same machine load.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import tempfile
import time

import numpy as np
import websockets

import web_latency  # the script's folder (benchmarks/) is on sys.path
from taskgames.sim.kitchen import CONTAINER_POS, MAKER_POS, TABLE_TOP
from taskgames.web.protocol import unpack_frame

GRASP = CONTAINER_POS + np.array([0.0, 0.0, 0.045])
OVER_MAKER = np.array([MAKER_POS[0], MAKER_POS[1] - 0.07, TABLE_TOP + 0.2])
INPUT_HZ = 30.0
SPEED = 0.25  # m/s of the target, about a person's hand with the keys
# (name, waypoint, grip, tilt in degrees, seconds to hold before the next phase or None)
PHASES = (("approach", GRASP + [0.0, -0.17, 0.0], 0.0, 0.0, None),
          ("reach", GRASP, 0.0, 0.0, None),
          ("close", GRASP, 1.0, 0.0, "holding"),
          ("lift", GRASP + [0.0, 0.0, 0.12], 1.0, 0.0, None),
          ("carry", OVER_MAKER, 1.0, 0.0, None),
          ("pour", OVER_MAKER, 1.0, 110.0, 3.0),
          ("untilt", OVER_MAKER, 1.0, 0.0, 1.5),
          ("return", GRASP + [0.0, 0.0, 0.08], 1.0, 0.0, None),
          ("lower", GRASP + [0.0, 0.0, 0.005], 1.0, 0.0, None),
          ("release", GRASP + [0.0, 0.0, 0.005], 0.0, 0.0, 0.5),
          ("retreat", GRASP + [0.0, -0.17, 0.0], 0.0, 0.0, None))


def start_server(store: str, fps: float, max_players: int, workers: int = 0,
                 ray: str | None = None):
    """``taskgames play`` on a free loopback port, not pinned, with ``workers`` trial worker
    processes (0: in-thread) or Ray actors at ``ray``; returns (process, ws URL)."""
    return web_latency.start_server(store, fps, None, max_players, workers, ray)


class Bot:
    """One bot player; :meth:`run` returns its figures."""

    def __init__(self, url: str, seconds: float) -> None:
        self.url, self.seconds = url, seconds
        self.sent: dict[int, float] = {}
        self.lat: list[float] = []
        self.acked = 0
        self.frames = 0
        self.first_frame = self.last_frame = None
        self.rtf = float("nan")
        self.hand = None
        self.holding = False
        self.queued_s = 0.0
        self.queued = False
        self.refused = None
        self.score = None

    async def run(self) -> dict:
        t0 = time.monotonic()
        try:
            async with websockets.connect(self.url, max_size=None, open_timeout=60) as ws:
                await self._session(ws, t0)
        except websockets.ConnectionClosed as exc:
            self.refused = self.refused or f"closed {exc.rcvd.code if exc.rcvd else '?'}"
        return {"lat": np.array(self.lat) * 1e3, "frames": self.frames,
                "fps": (self.frames - 1) / (self.last_frame - self.first_frame)
                if self.frames > 1 and self.last_frame > self.first_frame else 0.0,
                "rtf": self.rtf, "queued": self.queued, "queued_s": self.queued_s,
                "refused": self.refused, "score": self.score}

    async def _session(self, ws, t0: float) -> None:
        while True:  # welcome, or a place in line first
            ev = json.loads(await ws.recv())
            if ev["type"] == "queued":
                self.queued = True
            elif ev["type"] == "welcome":
                break
            elif ev["type"] == "error":
                self.refused = ev["error"]
                return
        self.queued_s = time.monotonic() - t0
        await ws.send(json.dumps({"type": "consent"}))
        while json.loads(await ws.recv())["type"] != "trial":
            pass
        reader = asyncio.create_task(self._read(ws))
        try:
            await self._play(ws)
            await ws.send(json.dumps({"type": "finish"}))
            await asyncio.wait_for(reader, 30.0)
        finally:
            reader.cancel()

    async def _read(self, ws) -> None:
        async for m in ws:
            if not isinstance(m, bytes):
                ev = json.loads(m)
                if ev["type"] == "score":
                    self.score = ev.get("score")
                    return
                continue
            now = time.monotonic()
            f = unpack_frame(m)
            self.frames += 1
            self.first_frame = self.first_frame or now
            self.last_frame = now
            for s in range(self.acked + 1, f["seq"] + 1):
                if s in self.sent:
                    self.lat.append(now - self.sent.pop(s))
            self.acked = max(self.acked, f["seq"])
            self.rtf = f["rtf"]
            self.hand = f["bodies"][0][:3].astype(float)
            self.holding = bool(f["flags"] & 1)

    async def _play(self, ws) -> None:
        deadline = time.monotonic() + self.seconds
        while self.hand is None and time.monotonic() < deadline:
            await asyncio.sleep(0.01)
        target = None if self.hand is None else self.hand.copy()
        tilt, seq, period = 0.0, 0, 1.0 / INPUT_HZ
        for _, goal, grip, want_tilt, hold in PHASES:
            since = None
            while time.monotonic() < deadline:
                step = goal - target
                dist = float(np.linalg.norm(step))
                target = goal.copy() if dist <= SPEED * period else \
                    target + step * (SPEED * period / dist)
                turn = 60.0 * period  # degrees per input, as the page's keys turn it
                tilt = want_tilt if abs(want_tilt - tilt) <= turn else \
                    tilt + math.copysign(turn, want_tilt - tilt)
                seq += 1
                self.sent[seq] = time.monotonic()
                await ws.send(json.dumps({"type": "target", "seq": seq, "pos": target.tolist(),
                                          "tilt": tilt, "grip": grip}))
                await asyncio.sleep(period)
                there = float(np.linalg.norm(self.hand - goal)) < 0.01 and tilt == want_tilt
                if hold == "holding":
                    if self.holding:
                        break
                elif there and hold is None:
                    break
                elif there:
                    since = since or time.monotonic()
                    if time.monotonic() - since >= hold:
                        break


async def crowd(url: str, n: int, seconds: float) -> list[dict]:
    """``n`` bots arriving at once."""
    return await asyncio.gather(*(Bot(url, seconds).run() for _ in range(n)))


def pct(a: np.ndarray, q: float) -> float:
    return float(np.percentile(a, q)) if len(a) else float("nan")


def row(res: list[dict]) -> str:
    """One table row's figures (after workers, bots and load)."""
    lat = np.concatenate([r["lat"] for r in res])
    rtf = [r["rtf"] for r in res if r["frames"]]
    fps = [r["fps"] for r in res if r["frames"]]
    q = [r for r in res if r["queued"]]
    return (f"{pct(lat, 50):>7.1f} {pct(lat, 95):>7.1f} "
            f"{np.median(fps) if fps else 0:>8.1f} {min(rtf, default=0):>7.2f} "
            f"{np.median(rtf) if rtf else 0:>7.2f} {len(q):>6} "
            f"{max((r['queued_s'] for r in q), default=0):>6.1f} "
            f"{sum(r['refused'] is not None for r in res):>7} "
            f"{sum(r['score'] is not None for r in res):>4}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bots", type=int, nargs="+", default=[1, 2, 4, 8])
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--seconds", type=float, default=40.0, help="wall-time bound per trial")
    ap.add_argument("--max-players", type=int, default=None,
                    help="players served at once (default: the largest N)")
    ap.add_argument("--max-bots", type=int, default=32)
    ap.add_argument("--workers", type=int, nargs="+", default=[0],
                    help="trial worker processes of the server; several: one server each, "
                         "side by side (0: trials in the server process, the reference)")
    ap.add_argument("--ray", default=None,
                    help="trials in Ray actors (auto, local, HOST:PORT); --workers actors")
    args = ap.parse_args()
    if max(args.bots) > args.max_bots or min(args.bots) < 1:
        ap.error(f"--bots must be 1..{args.max_bots}, got {args.bots}")
    print(f"machine: {os.cpu_count()} cores; {args.fps:g} Hz stream, inputs at {INPUT_HZ:g} Hz, "
          f"each trial bounded to {args.seconds:g} s of wall time")
    print(f"{'workers':>7} {'bots':>4} {'load1':>5} {'p50 ms':>7} {'p95 ms':>7} {'fps/bot':>8} "
          f"{'rtf min':>7} {'rtf med':>7} {'queued':>6} {'wait s':>6} {'refused':>7} "
          f"{'held':>4}")
    # Each N runs on every server in turn, so the load of the machine is alike for both.
    with tempfile.TemporaryDirectory() as tmp:
        servers = []
        try:
            for w in args.workers:
                servers.append((f"{w}{' ray' if args.ray else ''}", *start_server(
                    f"{tmp}/eps{w}", args.fps, args.max_players or max(args.bots), w,
                    args.ray)))
            for n in args.bots:
                for label, _, url in servers:
                    load = os.getloadavg()[0]
                    res = asyncio.run(crowd(url, n, args.seconds))
                    print(f"{label:>7} {n:>4} {load:>5.1f} {row(res)}", flush=True)
        finally:
            for _, proc, _ in servers:
                proc.terminate()
                proc.wait(60)
    print(f"load average after: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
