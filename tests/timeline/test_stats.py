import pytest

from taskgames.timeline.stats import STATS_SCHEMA, episode_stats, pancake, stats_table
from taskgames.timeline.synthetic import scripted_pour


def test_episode_stats_ground_truth(pour):
    s = episode_stats(pour)
    assert (s["spilled"], s["on_maker"], s["left_in_container"]) == (2, 16, 2)
    assert s["pancake_formed"] and s["roundness"] > 0.8
    # Held above the maker from about 2.2 s to 5.8 s.
    assert s["time_above_target"] == pytest.approx(3.6, abs=0.05)
    assert s["pour_height_mean"] == pytest.approx(0.125, abs=1e-3)  # 0.90 m - plate top 0.775
    # 30° → 60° over 0.5 s, 60° for 1 s, 60° → 30° over 0.5 s: mean 52.5°.
    assert s["pour_angle_mean"] == pytest.approx(52.5, abs=0.5)
    assert s["tilt_duration"] == pytest.approx(2.0, abs=0.02)
    assert s["container"] == "mug" and s["viscosity"] == 3 and s["fill_level"] is None


def test_no_pancake_from_a_streak():
    import numpy as np

    xy = np.stack([np.linspace(0, 0.1, 30), np.zeros(30) + 1e-4 * np.arange(30) % 3], 1)
    out = pancake(xy, 0.085)
    assert not out["pancake_formed"] and out["roundness"] < 0.2


def test_stats_table_columns_and_rows():
    eps = [scripted_pour(episode_id="a", trial=0),
           scripted_pour(episode_id="b", trial=1, n_pour=4, n_spill=10)]
    t = stats_table(eps)
    assert t.schema == STATS_SCHEMA and t.num_rows == 2
    rows = t.to_pylist()
    assert rows[1]["spilled"] == 10 and rows[1]["on_maker"] == 4
    assert rows[1]["pancake_formed"] is False  # too few particles on the maker
