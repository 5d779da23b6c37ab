"""The games: setup, instructions, conditions and scoring, one file per game."""

from taskgames.games.base import Game, Trial
from taskgames.games.pour_amount import FILL_LEVELS, PourAmount
from taskgames.games.pour_no_spill import PourNoSpill

GAMES: dict[str, type[Game]] = {
    "pour-no-spill": PourNoSpill,
    "pour-amount": PourAmount,
}


def get_game(name: str, **kwargs) -> Game:
    """Instantiate a game by its registry name."""
    try:
        cls = GAMES[name]
    except KeyError:
        raise ValueError(f"unknown game {name!r}; choose one of {sorted(GAMES)}") from None
    return cls(**kwargs)


__all__ = ["FILL_LEVELS", "GAMES", "Game", "PourAmount", "PourNoSpill", "Trial", "get_game"]
