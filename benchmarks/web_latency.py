"""Input-to-display latency of the browser game on loopback, and players per core.

The game server runs as `taskgames play` in a subprocess pinned to one CPU core. Headless
WebSocket players (this process) send a target every 50 ms, stamped with the monotonic clock
(shared by both processes on one machine); the server stamps when the input went into the
simulation (``applied_at`` in the frame header), and the player stamps when the first frame
showing it arrives and is decoded (its "display"; a browser adds up to one animation frame).

Part 1: latency at the streaming rate (default 30 Hz) with one player.
Part 2: players at once on that one core, 1, 2, ... until the simulation falls behind wall time
(real-time factor < 0.97 for any player), beside the reference: how many times real time the
bare headless loop (kitchen step + monitors, no server) runs on this machine.

    .venv/bin/python benchmarks/web_latency.py [--seconds 10] [--fps 30] [--max-players 6]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import websockets

from taskgames.web.protocol import unpack_frame

TASKGAMES = str(Path(sys.executable).with_name("taskgames"))


def start_server(store: str, fps: float, core: int | None, max_players: int,
                 workers: int = 0, ray: str | None = None):
    """``taskgames play`` on a free loopback port (pinned to ``core`` unless None, its worker
    processes too) with ``workers`` trial workers (0: trials in the server process) or Ray
    actors at ``ray``; returns (process, ws URL). benchmarks/web_load.py uses it too."""
    def pin() -> None:
        if core is not None:
            os.sched_setaffinity(0, {core})

    proc = subprocess.Popen(
        [TASKGAMES, "play", "--port", "0", "--store", store, "--trials", "1", "--fps", str(fps),
         "--max-players", str(max_players), "--seed", "0", "--workers", str(workers),
         *(["--ray", ray] if ray else [])],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, preexec_fn=pin,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    line = proc.stdout.readline()
    if " at http://" not in line:
        proc.kill()
        raise RuntimeError(f"the server did not start: {line!r}")
    url = line.split(" at ")[1].split()[0]
    return proc, url.replace("http://", "ws://") + "ws"


async def player(ws_url: str, seconds: float, warmup: float = 2.0) -> dict:
    """One headless player: returns latencies (ms) and the final real-time factor."""
    async with websockets.connect(ws_url, max_size=None) as ws:
        await ws.recv()
        await ws.send(json.dumps({"type": "consent"}))
        while True:
            m = await ws.recv()
            if isinstance(m, str) and json.loads(m)["type"] == "trial":
                break
        sent: dict[int, float] = {}
        total, apply, show, rtf, sim0, wall0 = [], [], [], [], None, None
        t_start = time.monotonic()
        t_end = t_start + warmup + seconds
        acked = 0

        async def send_inputs() -> None:
            seq, rng = 0, np.random.default_rng(0)
            while time.monotonic() < t_end:
                seq += 1
                pos = [-0.22 + rng.uniform(-0.02, 0.02), -0.30, 0.95 + rng.uniform(-0.02, 0.02)]
                sent[seq] = time.monotonic()
                await ws.send(json.dumps({"type": "target", "seq": seq, "pos": pos,
                                          "tilt": 0.0, "grip": 0.0}))
                await asyncio.sleep(0.05)

        task = asyncio.create_task(send_inputs())
        while time.monotonic() < t_end:
            m = await ws.recv()
            if not isinstance(m, bytes):
                continue
            f = unpack_frame(m)
            now = time.monotonic()
            if now - t_start < warmup:
                acked = max(acked, f["seq"])
                continue
            if sim0 is None:
                sim0, wall0 = f["sim_time"], now
            for s in range(acked + 1, f["seq"] + 1):
                if s in sent:
                    total.append(now - sent[s])
                    apply.append(f["applied_at"] - sent[s])
                    show.append(now - f["applied_at"])
            acked = max(acked, f["seq"])
            rtf.append((f["sim_time"] - sim0) / max(now - wall0, 1e-9))
        await task
        await ws.send(json.dumps({"type": "finish"}))
        return {"total": np.array(total) * 1e3, "apply": np.array(apply) * 1e3,
                "show": np.array(show) * 1e3, "rtf": rtf[-1] if rtf else 0.0}


async def players(ws_url: str, n: int, seconds: float) -> list[dict]:
    return await asyncio.gather(*(player(ws_url, seconds) for _ in range(n)))


def headless_reference(seconds: float = 3.0) -> float:
    """Times real time of the bare headless loop (kitchen step + monitors) on this machine."""
    from taskgames.games import get_game
    from taskgames.record.collect import KITCHEN_TOLERANCES
    from taskgames.record.runner import Recorder
    from taskgames.sim.hand import HandCommand

    k = get_game("pour-no-spill").make_kitchen({"viscosity": 1}, rng=np.random.default_rng(0))
    k.settle(0.1)
    rec = Recorder(k, tolerances=KITCHEN_TOLERANCES)
    pos, quat = k.hand.pose(k.data)
    cmd = HandCommand(pos=pos, quat=quat, grip=0.0)
    n = int(seconds / k.model.opt.timestep)
    t = time.perf_counter()
    for _ in range(n):
        k.step(cmd)
        rec.step(k)
    return seconds / (time.perf_counter() - t)


def pct(a: np.ndarray, q: float) -> float:
    return float(np.percentile(a, q)) if len(a) else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="measured seconds per run")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--max-players", type=int, default=6)
    ap.add_argument("--core", type=int, default=0, help="CPU core the server is pinned to")
    ap.add_argument("--workers", type=int, default=0,
                    help="trial worker processes (pinned to the same core; 0: in-thread)")
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} "
          f"(1 min); server pinned to core {args.core}")
    os.sched_setaffinity(0, set(range(os.cpu_count() or 1)) - {args.core} or {args.core})
    with tempfile.TemporaryDirectory() as tmp:
        proc, url = start_server(f"{tmp}/eps", args.fps, args.core, args.max_players,
                                 args.workers)
        try:
            (one,) = asyncio.run(players(url, 1, args.seconds))
            print(f"\n1 player, {args.fps:g} Hz stream, {len(one['total'])} inputs:")
            print(f"  {'':28s} {'p50 ms':>8s} {'p95 ms':>8s}")
            for key, label in (("apply", "input -> in the simulation"),
                               ("show", "in the simulation -> shown"),
                               ("total", "input -> shown (end to end)")):
                print(f"  {label:28s} {pct(one[key], 50):8.1f} {pct(one[key], 95):8.1f}")
            print(f"  real-time factor {one['rtf']:.2f}")
            # The reference runs on the server's core while no one plays there.
            others = os.sched_getaffinity(0)
            os.sched_setaffinity(0, {args.core})
            ref = headless_reference()
            os.sched_setaffinity(0, others)
            print(f"\nplayers on one core (reference: the bare headless loop runs "
                  f"{ref:.2f}x real time on that core)")
            print(f"  {'players':>7s} {'min rtf':>8s} {'p50 ms':>8s} {'p95 ms':>8s}")
            sustained = 0
            for n in range(1, args.max_players + 1):
                res = asyncio.run(players(url, n, args.seconds))
                tot = np.concatenate([r["total"] for r in res])
                worst = min(r["rtf"] for r in res)
                print(f"  {n:7d} {worst:8.2f} {pct(tot, 50):8.1f} {pct(tot, 95):8.1f}")
                if worst < 0.97:
                    break
                sustained = n
            print(f"\nplayers one core sustains in real time: {sustained}")
        finally:
            proc.terminate()
            proc.wait(60)


if __name__ == "__main__":
    main()
