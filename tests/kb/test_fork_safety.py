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
