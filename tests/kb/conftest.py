"""Knowledge bases over scripted pours (known timings: taskgames.timeline.synthetic).

One SWI-Prolog engine serves the process and a new KnowledgeBase replaces the previous one,
so fixtures are module-scoped.
"""

from __future__ import annotations

import pytest

from taskgames.kb import POUR_RULE, KnowledgeBase
from taskgames.timeline.synthetic import scripted_pour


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
