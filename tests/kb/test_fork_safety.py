"""A forked copy of a knowledge base (a process pool) does not stop the parent's worker."""

import multiprocessing as mp

from taskgames.kb import KnowledgeBase
from taskgames.timeline.synthetic import scripted_pour


def _drop(kb):
    kb.close()
    del kb


def test_forked_child_leaves_the_worker_alone():
    with KnowledgeBase.from_episodes([scripted_pour(episode_id="ep-a")]) as kb:
        p = mp.get_context("fork").Process(target=_drop, args=(kb,))
        p.start()
        p.join(30)
        assert p.exitcode == 0
        assert kb.query("timeline(TL)") == [{"TL": "ep-a"}]
        assert kb._tmp.is_dir()


def test_a_pool_of_workers_serves_threads_at_once():
    import threading
    import time

    with KnowledgeBase.from_episodes([scripted_pour(episode_id="ep-a")], workers=2) as kb:
        assert len({w.pid for w in kb._workers}) == 2
        out, t0 = [], time.monotonic()

        def slow():
            try:
                kb.query("repeat, fail", timeout=1.0)
            except Exception as exc:  # noqa: BLE001
                out.append(type(exc).__name__)

        th = threading.Thread(target=slow)
        th.start()
        time.sleep(0.2)
        assert kb.query("timeline(TL)") == [{"TL": "ep-a"}]  # not stuck behind the slow one
        assert time.monotonic() - t0 < 0.9
        th.join()
        assert out == ["QueryError"]
