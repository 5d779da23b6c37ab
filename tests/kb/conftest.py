"""Knowledge bases over scripted pours (known timings: taskgames.timeline.synthetic).

One SWI-Prolog engine serves the process and a new KnowledgeBase replaces the previous one,
so fixtures are module-scoped.
"""

from __future__ import annotations

import pytest

from taskgames.kb import POUR_RULE, KnowledgeBase
from taskgames.timeline.synthetic import scripted_pour


def write_pours(root, n: int = 3):
    """``n`` scripted pours (viscosity 2, 3, ...; ``i`` particles spilled) as episode folders
    ``ep-0`` .. under ``root``; returns ``root``."""
    from taskgames.record.episode import write_episode

    for i in range(n):
        ep = scripted_pour(episode_id=f"ep-{i}", trial=i, n_spill=i,
                           condition={"viscosity": 2 + i, "container": "mug", "fill_level": None})
        write_episode(root / f"ep-{i}", ep.meta, ep.world, ep.contacts, ep.inputs)
    return root


def episodes():
    return [
        scripted_pour(episode_id="ep-a", trial=0,
                      condition={"viscosity": 2, "container": "mug", "fill_level": None}),
        scripted_pour(episode_id="ep-b", trial=1, n_pour=10, n_spill=6,
                      condition={"viscosity": 7, "container": "mug", "fill_level": None}),
        scripted_pour(episode_id="ep-flat", trial=2, tilt_deg=0.0,
                      condition={"viscosity": 7, "container": "mug", "fill_level": None}),
    ]


@pytest.fixture(scope="module")
def kb():
    return KnowledgeBase.from_episodes(episodes(), rules=[POUR_RULE])


@pytest.fixture(scope="module")
def facts(tmp_path_factory):
    """A facts file of one scripted pour (episode ``ep-a``), for query workers of their own."""
    from taskgames.kb.facts import write_facts
    from taskgames.timeline import Timeline
    from taskgames.timeline.index import index_from_timeline

    tl = Timeline.from_episode(scripted_pour(episode_id="ep-a"))
    path = tmp_path_factory.mktemp("facts") / "facts.pl"
    with open(path, "w", encoding="utf-8") as fh:
        write_facts(fh, [index_from_timeline(tl, {})], tl.config.eps)
    return path
