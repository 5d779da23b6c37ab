"""Scripted pours with known timings (taskgames.timeline.synthetic documents the script)."""

from __future__ import annotations

import pytest

from taskgames.timeline import Timeline
from taskgames.timeline.synthetic import scripted_pour


@pytest.fixture(scope="session")
def pour():
    """20 particles: 16 poured onto the maker, 2 spilled on the table, 2 left in the mug."""
    return scripted_pour()


@pytest.fixture(scope="session")
def pour_tl(pour):
    return Timeline.from_episode(pour)
