"""Trials in Ray actors (``play --ray``): a real local Ray instance started by the server."""

from __future__ import annotations

import asyncio
import gc
import os
import subprocess
import sys
import textwrap

import pytest

from taskgames.record.store import EpisodeStore
from tests.web.test_pool import grasp_lift_finish
from tests.web.web_helpers import wait_until


def test_without_ray_nothing_imports_ray(tmp_path):
    code = textwrap.dedent(f"""
        import sys
        from taskgames.cli import app
        from taskgames.commands import web
        from taskgames.web.server import create_app
        create_app(store={str(tmp_path / "eps")!r}, workers=1)
        assert "ray" not in sys.modules, sorted(m for m in sys.modules if "ray" in m)
    """)
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_a_session_plays_in_a_ray_actor_and_stores_its_episode(start_server):
    ray = pytest.importorskip("ray")  # the `ray` extra; `make test` installs it
    if ray.is_initialized():
        pytest.skip("Ray is already initialised in this process")
    srv = start_server(ray="local", workers=1, n_trials=1)
    pool = srv.game.pool
    assert ray.is_initialized() and pool.what == "Ray actor" and pool.ready() == 1
    (link,) = pool.links
    assert link.info["pid"] != os.getpid()  # the trial runs in the actor's process

    _, score = asyncio.run(grasp_lift_finish(srv.ws_url))
    assert score["status"] == "complete" and score["stored"], score
    wait_until(lambda: srv.status()["episodes_saved"] == 1, what="the episode counted")
    store = EpisodeStore.open(srv.store)
    assert store.ids() == [score["episode_id"]]
    meta = store.meta(score["episode_id"])
    assert meta["status"] == "complete" and meta["player"].startswith("web:")
    # The same worker code as local processes: an actor that dies is replaced the same way.
    ray.kill(link.handle.actor)
    wait_until(lambda: pool.replaced == 1 and pool.ready() == 1, 120, "a new actor")
    (again,) = pool.links
    assert again is not link and again.info["pid"] != link.info["pid"]
    _, score = asyncio.run(grasp_lift_finish(srv.ws_url))
    assert score["stored"] and len(EpisodeStore.open(srv.store).ids()) == 2

    srv.server.should_exit = True  # shutdown stops the actors and the private Ray instance
    wait_until(lambda: not ray.is_initialized(), 90, "ray.shutdown at server shutdown")
    # The pool and its links outlive the server; an actor handle or object ref freed after
    # ray.shutdown makes Ray end the whole process ("the core worker has already been
    # shutdown"), as it once did to the test run a few tests later: they are dropped before.
    assert link.handle.actor is None and again.handle.ref is None
    gc.collect()
    assert not ray.is_initialized()
