"""Game definitions: trial structure, shuffling, conditions, scores."""

from collections import Counter

import numpy as np
import pytest

from taskgames.games import FILL_LEVELS, GAMES, get_game


def test_registry_is_explicit():
    assert set(GAMES) == {"pour-no-spill", "pour-amount"}


def test_unknown_game_names_the_choices():
    with pytest.raises(ValueError, match="unknown game 'pour-tea'"):
        get_game("pour-tea")


def test_pour_no_spill_has_80_trials_10_per_level_shuffled_by_seed():
    g = get_game("pour-no-spill")
    trials = g.trials(seed=3)
    assert len(trials) == 80
    assert Counter(t.condition["viscosity"] for t in trials) == {v: 10 for v in range(1, 9)}
    again = [t.condition for t in g.trials(seed=3)]
    other = [t.condition for t in g.trials(seed=4)]
    assert [t.condition for t in trials] == again != other
    assert [t.index for t in trials] == list(range(80))


def test_pour_amount_has_40_trials_per_container_spread_over_fill_levels():
    g = get_game("pour-amount")
    trials = g.trials(seed=0)
    assert len(trials) == 80
    c = Counter((t.condition["container"], t.condition["fill_level"]) for t in trials)
    assert c == {(k, lv): 10 for k in ("mug", "bottle") for lv in FILL_LEVELS}
    assert g.target_amount(trials[0].condition) == FILL_LEVELS[1] == 20


def test_fewer_trials_cover_the_conditions_evenly():
    trials = get_game("pour-no-spill").trials(seed=0, n_trials=16)
    assert Counter(t.condition["viscosity"] for t in trials) == {v: 2 for v in range(1, 9)}


@pytest.mark.parametrize(
    ("game", "condition", "message"),
    [
        ("pour-amount", {"container": "mug", "fill_level": 5}, "fill level must be 1..4, got 5"),
        ("pour-amount", {"container": "cup", "fill_level": 1}, "container must be one of"),
        ("pour-no-spill", {"viscosity": 12}, "viscosity level must be an integer 1..8"),
        ("pour-no-spill", {"viscosity": 2, "colour": "red"}, "unknown condition keys"),
        ("pour-no-spill", {}, "needs a viscosity level"),
    ],
)
def test_bad_conditions_are_named(game, condition, message):
    with pytest.raises(ValueError, match=message):
        get_game(game).make_kitchen(condition, rng=np.random.default_rng(0))


def test_scores():
    ns = get_game("pour-no-spill", n_particles=80)
    assert ns.score({"on_maker": 80, "in_container": 0, "spilled": 0}, {})["points"] == 100
    assert ns.score({"on_maker": 60, "in_container": 0, "spilled": 20}, {})["points"] == 25
    pa = get_game("pour-amount")
    s = pa.score({"on_maker": 23, "in_container": 17, "spilled": 0}, {})
    assert s["error"] == 3 and s["target"] == 20 and s["points"] == 70


def test_instructions_are_steps_of_text():
    for cls in GAMES.values():
        assert len(cls.instructions) >= 4 and all(isinstance(s, str) for s in cls.instructions)
