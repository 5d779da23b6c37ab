"""Simulated players: they pour, spill less with thicker mix, and hit the target amount."""

import numpy as np
import pytest

from taskgames.games import get_game
from taskgames.players import PLAYERS, ScriptedPlayer
from taskgames.players.play import play_trial


def play(game_name, condition, trial_index, seed=0, player="scripted"):
    game = get_game(game_name)
    rng = np.random.default_rng(seed)
    k = game.make_kitchen(condition, rng=rng)
    k.settle()
    source = PLAYERS[player](k, trial_index=trial_index, rng=rng,
                             target=game.target_amount(condition))
    cmds = []
    status = play_trial(k, source, duration_limit=game.duration_limit,
                        on_command=lambda t, c: cmds.append((t, *c.pos, *c.quat, c.grip)))
    return status, k.particle_counts(), np.array(cmds)


def test_player_is_deterministic_given_its_generator():
    a = play("pour-amount", {"container": "mug", "fill_level": 1}, 0, seed=5)
    b = play("pour-amount", {"container": "mug", "fill_level": 1}, 0, seed=5)
    assert a[0] == b[0] == "complete"
    assert a[1] == b[1]
    np.testing.assert_array_equal(a[2], b[2])


@pytest.mark.slow
def test_spills_fall_as_viscosity_rises():
    runny = [play("pour-no-spill", {"viscosity": 1}, i, seed=i)[1]["spilled"] for i in (2, 7)]
    thick = [play("pour-no-spill", {"viscosity": 7}, i, seed=i)[1]["spilled"] for i in (2, 7)]
    assert np.mean(runny) > np.mean(thick)
    assert np.mean(runny) >= 2


@pytest.mark.slow
def test_pour_amount_lands_near_the_target_in_most_trials():
    conds = [("mug", 2), ("mug", 3), ("bottle", 2), ("bottle", 4)]
    errors = []
    for i, (c, lv) in enumerate(conds):
        status, counts, _ = play("pour-amount", {"container": c, "fill_level": lv}, 4 + i,
                                 seed=i)
        assert status == "complete"
        errors.append(counts["on_maker"] - 20)
    assert sum(abs(e) <= 5 for e in errors) >= 3, errors


def test_learning_lowers_the_carrying_height_over_trials():
    game = get_game("pour-no-spill")
    k = game.make_kitchen({"viscosity": 3}, rng=np.random.default_rng(0))
    first = ScriptedPlayer(k, trial_index=0, rng=np.random.default_rng(0))
    late = ScriptedPlayer(k, trial_index=60, rng=np.random.default_rng(0))
    assert late.carry_height < first.carry_height
    assert late.speed > first.speed


@pytest.mark.slow
def test_careful_pourer_empties_a_bottle_that_holds_just_the_target():
    # The shoulder holds the last particles until the bottle is nearly upside down (at the
    # 150° that serves fuller bottles 3-7 of 20 stayed in).
    status, counts, cmds = play("pour-amount", {"container": "bottle", "fill_level": 1}, 3,
                                seed=1)
    assert status == "complete"
    assert counts["on_maker"] >= 18, counts
    tilt = np.degrees(2 * np.arctan2(np.abs(cmds[:, 5]), cmds[:, 4]))
    assert tilt.max() > 160
