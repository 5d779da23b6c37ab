"""Trials in worker processes (``web.pool``): real server, real WebSockets, real processes."""

from __future__ import annotations

import asyncio
import os
import signal

import numpy as np
import pyarrow.parquet as pq
import websockets

from taskgames.record.store import EpisodeStore
from taskgames.sim.kitchen import CONTAINER_POS
from tests.web.web_helpers import Player, async_wait_until, wait_until

GRASP_POINT = CONTAINER_POS + np.array([0.0, 0.0, 0.045])


async def grasp_lift_finish(url: str) -> tuple[Player, dict]:
    """One player: consent, grasp the mug, lift it, finish; returns it and its score."""
    async with websockets.connect(url, open_timeout=60) as ws:
        p = Player(ws)
        await p.start()
        await p.move_to(GRASP_POINT + [0.0, -0.17, 0.0], timeout=120)
        await p.move_to(GRASP_POINT, timeout=120)
        await p.target(GRASP_POINT, grip=1.0)
        await p.recv_until(lambda m: m["type"] == "frame" and m["flags"] & 1, 120)
        await p.move_to(GRASP_POINT + [0.0, 0.0, 0.06], grip=1.0, timeout=120)
        await p.send({"type": "finish"})
        return p, await p.recv_until(lambda m: m["type"] == "score", 120)


def shape_of(store, eid: str) -> tuple:
    """What an episode's format is: meta keys and the three tables' schemas."""
    folder = EpisodeStore.open(store).folder(eid)
    meta = EpisodeStore.open(store).meta(eid)
    return (sorted(meta), *(pq.read_schema(folder / f"{t}.parquet")
                            for t in ("world", "contacts", "inputs")))


def test_players_on_two_workers_score_and_store_as_in_thread(start_server):
    srv = start_server(workers=2, n_trials=1)
    pool = srv.game.pool
    assert pool.ready() == 2
    pids = {ln.info["pid"] for ln in pool.links}
    assert len(pids) == 2 and os.getpid() not in pids  # two processes, not the server's

    async def crowd():
        return await asyncio.gather(*(grasp_lift_finish(srv.ws_url) for _ in range(2)))

    results = asyncio.run(crowd())
    for p, score in results:
        assert score["status"] == "complete" and score["stored"], score
        assert p.frames > 10
    wait_until(lambda: srv.status()["episodes_saved"] == 2, what="both episodes counted")
    store = EpisodeStore.open(srv.store)
    ids = set(store.ids())
    assert ids == {s["episode_id"] for _, s in results}
    # The same episode format as a trial played in a thread of the server process.
    ref = start_server(workers=0, n_trials=1)
    _, score = asyncio.run(grasp_lift_finish(ref.ws_url))
    assert score["stored"]
    want = shape_of(ref.store, score["episode_id"])
    for eid in ids:
        assert shape_of(srv.store, eid) == want
        assert store.meta(eid)["status"] == "complete"


def test_killed_worker_closes_its_session_cleanly_and_the_next_plays(start_server):
    srv = start_server(workers=2, n_trials=1)
    pool = srv.game.pool

    async def killed():
        async with websockets.connect(srv.ws_url) as ws:
            p = Player(ws)
            await p.start()
            await p.recv_until(lambda m: m["type"] == "frame")
            (link,) = [ln for ln in pool.links if ln.trials]
            os.kill(link.info["pid"], signal.SIGKILL)
            err = await p.recv_until(lambda m: m["type"] == "error", 30)
            try:
                await asyncio.wait_for(ws.recv(), 30)
            except websockets.ConnectionClosed as exc:
                return err, exc.rcvd.code, link.info["pid"]
            raise AssertionError("the session went on after its worker died")

    err, code, dead = asyncio.run(killed())
    assert "stopped" in err["error"] and "killed by signal 9" in err["error"]
    assert code == 1011
    wait_until(lambda: pool.replaced == 1 and pool.ready() == 2, 120, "a new worker")
    assert dead not in {ln.info["pid"] for ln in pool.links}

    async def next_one():
        async with websockets.connect(srv.ws_url) as ws:
            p = Player(ws)
            await p.start()
            await p.recv_until(lambda m: m["type"] == "frame")
            await p.send({"type": "finish"})
            return await p.recv_until(lambda m: m["type"] == "score", 60)

    assert asyncio.run(next_one())["status"] == "complete"
    assert srv.status()["players"] == 0 or wait_until(lambda: srv.status()["players"] == 0)


def test_flooding_a_stalled_worker_does_not_grow_what_the_front_holds(start_server):
    """A client floods inputs while its worker cannot read (stopped): at most one input of
    that trial waits in the front, and the worker plays on when it continues."""
    srv = start_server(workers=1, n_trials=1, rate=5000.0, burst=5000.0, flood_close=10**6)
    (link,) = srv.game.pool.links

    async def flood():
        async with websockets.connect(srv.ws_url) as ws:
            p = Player(ws)
            await p.start()
            await p.recv_until(lambda m: m["type"] == "frame")
            os.kill(link.info["pid"], signal.SIGSTOP)
            try:
                most = 0
                for _ in range(3000):
                    await p.target(GRASP_POINT + [0.0, -0.1, 0.0])
                    most = max(most, link.pending())
                await async_wait_until(lambda: link.pending() <= 1, 10, "the front's outbox")
            finally:
                os.kill(link.info["pid"], signal.SIGCONT)
            seq = p.seq
            await p.frame_after(seq)  # the newest input reached the worker and was applied
            await p.send({"type": "finish"})
            await p.recv_until(lambda m: m["type"] == "score", 60)
            return most

    most = asyncio.run(flood())
    assert most <= 2, most  # one input of this trial (+ the finish at most), not thousands
