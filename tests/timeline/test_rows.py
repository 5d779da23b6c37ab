"""Values read from the episode's Parquet file are exactly Timeline.value_rows (real episodes)."""

from __future__ import annotations

import numpy as np
import pytest

from taskgames.record.episode import read_episode
from taskgames.timeline import Interval, Timeline
from taskgames.timeline.index import read_index
from taskgames.timeline.rows import value_rows_from_episode
from taskgames.timeline.timeline import FUNCTIONS


@pytest.fixture(scope="module")
def episodes(recorded_store):
    out = []
    for d in sorted(p for p in recorded_store.iterdir() if (p / "meta.json").is_file()):
        out.append((d, Timeline.from_episode(read_episode(d)), read_index(d)))
    return out


def intervals(tl: Timeline, obj: str) -> list:
    t = tl.states.time[tl.states.slices[obj]]
    b, e, eps = tl.t_begin, tl.t_end, tl.config.eps
    mid = t[len(t) // 2]
    out = [(b, e), (b, b), (e, e), (b - 1.0, b - 0.5), (e + 0.1, e + 1.0), (b - 1.0, e + 1.0),
           (mid, mid), (mid - eps, mid + eps), (mid + eps / 2, mid + 0.3), (mid, e),
           Interval(0.25 * (b + e), 0.5 * (b + e)), [float(t[-1]), float(t[-1])]]
    held = tl.holds_tt("held", "hand", "mug")
    out += list(held)[:2]
    return out


def objects(tl: Timeline) -> list[str]:
    particles = tl.states.names_of_type("particle")
    return [particles[0], particles[len(particles) // 2], particles[-1], *tl.bodies]


@pytest.mark.parametrize("function", FUNCTIONS)
def test_value_rows_from_parquet_equal_the_timeline(episodes, function):
    n = 0
    for d, tl, idx in episodes:
        for obj in objects(tl):
            for iv in intervals(tl, obj):
                want = tl.value_rows(function, obj, iv)
                assert value_rows_from_episode(d, idx, function, obj, iv) == want, (obj, iv)
                n += len(want)
    assert n > 100


def test_data_rows_name_the_bodies_in_contact(episodes):
    d, tl, idx = episodes[0]
    held = tl.holds_tt("held", "hand", "mug")[0]
    rows = value_rows_from_episode(d, idx, "data", "mug", held)
    assert rows and all("hand" in r[1][6] for r in rows[1:-1])
    assert rows == tl.value_rows("data", "mug", held)


def test_unknown_object_or_function_is_refused(episodes):
    d, tl, idx = episodes[0]
    with pytest.raises(KeyError, match="no object"):
        value_rows_from_episode(d, idx, "position", "nothing_here", (0.0, 1.0))
    with pytest.raises(KeyError, match="no object"):
        value_rows_from_episode(d, idx, "position", "mix", (0.0, 1.0))  # a liquid: no states
    with pytest.raises(ValueError, match="unknown function"):
        value_rows_from_episode(d, idx, "colour", "mug", (0.0, 1.0))


def test_rows_are_read_without_the_whole_table(episodes):
    """Only the object's rows up to the interval's end come back from the scan."""
    from taskgames.timeline.rows import simulator_rows

    d, tl, idx = episodes[0]
    p = tl.states.names_of_type("particle")[0]
    t, V = simulator_rows(d, tl.config.eps, p, (tl.t_begin, tl.t_begin))
    assert t.shape == (1,) and V.shape == (1, 19) and V.dtype == np.float32
