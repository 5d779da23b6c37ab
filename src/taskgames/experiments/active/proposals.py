"""Situations the robot makes up for the pour-amount game, and which of them it asks for.

The condition space is target × container × fill level (× viscosity): every combination is
checked here and by the game (``check_condition``) before anything is queued; what the game
cannot play, or what would not teach the robot, is returned as a :class:`Rejected` with the
reason, never queued. Two ways to pick a round's conditions from the playable ones:
:func:`pick_active` (the weakest situations by :mod:`.scoring`) and :func:`pick_uniform` (the
baseline: drawn uniformly at random, with replacement).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from taskgames.experiments.active.scoring import SituationScore, situation_key
from taskgames.games.pour_amount import FILL_LEVELS, VISCOSITY
from taskgames.sim.containers import CONTAINERS

TARGETS = (10, 15, 20, 25, 30)
"""Targets of the condition space (particles); the games were played at 20."""
CONTAINER_NAMES = ("mug", "bottle")
GAME = "pour-amount"


class ProposalError(ValueError):
    """A made-up condition that cannot be queued; the message is the reason."""


@dataclass(frozen=True)
class Rejected:
    """A proposal that was not queued and why."""

    condition: dict
    reason: str


def check_proposal(condition: Mapping, *, viscosity: int = VISCOSITY, game=None) -> dict:
    """The normalised condition ``{"viscosity", "container", "fill_level", "target"}``.

    Raises :class:`ProposalError` naming the value and why: unknown keys, a container or fill
    level the game does not have, a target outside 1..80 or larger than the container holds at
    that fill level, a viscosity other than the robot's (``viscosity``; ρ carries no viscosity,
    so demonstrations of another mix would teach it another flow), or whatever the game's own
    ``check_condition`` refuses.
    """
    if not isinstance(condition, Mapping):
        raise ProposalError(f"a condition is a mapping of container, fill_level and target, "
                            f"got {type(condition).__name__}")
    unknown = sorted(set(condition) - {"container", "fill_level", "target", "viscosity"})
    if unknown:
        raise ProposalError(f"unknown condition keys {unknown}; the pour-amount game takes "
                            "container, fill_level, target and viscosity")
    c = condition.get("container")
    if c not in CONTAINERS:
        raise ProposalError(f"container {c!r} is not one of {sorted(CONTAINERS)}")
    lv = condition.get("fill_level")
    if isinstance(lv, bool) or not isinstance(lv, int | np.integer) or int(lv) not in FILL_LEVELS:
        raise ProposalError(f"fill level {lv!r} is not one of {sorted(FILL_LEVELS)}")
    lv = int(lv)
    tg = condition.get("target", 20)
    if isinstance(tg, bool) or not isinstance(tg, int | np.integer) or \
            not 1 <= int(tg) <= max(FILL_LEVELS.values()):
        raise ProposalError(f"target {tg!r} is out of range: a whole number of particles from 1 "
                            f"to {max(FILL_LEVELS.values())}")
    tg = int(tg)
    if tg > FILL_LEVELS[lv]:
        raise ProposalError(f"target {tg} is more than a {c} at fill level {lv} holds "
                            f"({FILL_LEVELS[lv]} particles); choose a fill level of at least "
                            f"{min(k for k, v in FILL_LEVELS.items() if v >= tg)}")
    vi = condition.get("viscosity", viscosity)
    if vi != viscosity:
        raise ProposalError(f"viscosity {vi!r} is not the robot's mix ({viscosity}): ρ has no "
                            "viscosity feature, so demonstrations of another mix would teach "
                            "it another flow")
    out = {"viscosity": int(viscosity), "container": c, "fill_level": lv, "target": tg}
    if game is None:
        from taskgames.games import PourAmount

        game = PourAmount()
    try:
        out = dict(game.check_condition(out))
    except ValueError as exc:
        raise ProposalError(f"the {game.name} game cannot play {out}: {exc}") from exc
    return out


def condition_space(*, targets: Iterable[int] = TARGETS,
                    containers: Iterable[str] = CONTAINER_NAMES,
                    fill_levels: Iterable[int] = tuple(FILL_LEVELS),
                    viscosities: Iterable[int] = (VISCOSITY,), viscosity: int = VISCOSITY,
                    game=None) -> tuple[list[dict], list[Rejected]]:
    """Every combination, checked: (playable conditions, rejected ones with reasons)."""
    ok, rejected = [], []
    for tg in targets:
        for c in containers:
            for lv in fill_levels:
                for vi in viscosities:
                    cond = {"container": c, "fill_level": lv, "target": tg, "viscosity": vi}
                    try:
                        ok.append(check_proposal(cond, viscosity=viscosity, game=game))
                    except ProposalError as exc:
                        rejected.append(Rejected(cond, str(exc)))
    return ok, rejected


def pick_active(scores: Sequence[SituationScore], k: int, *, rng: np.random.Generator,
                repeat_discount: float = 0.25, per_situation: int = 1) -> list[dict]:
    """The ``k`` weakest situations, greedily, ``per_situation`` demonstrations each.

    After a situation is picked its score is multiplied by ``repeat_discount``, so a round is
    spread over the misses (a miss by 15 particles, score 5, falls to 1.25, below a miss by 4)
    and only a very weak one is picked twice; ties are broken at random. With
    ``per_situation`` > 1 every pick asks for that many demonstrations of the situation (the
    last pick for what is left of ``k``): one demonstration among 40 barely moves a mixture's
    components (docs/pour_amount_robot.md §6).
    """
    if k < 0:
        raise ValueError(f"k must be >= 0, got {k!r}")
    if isinstance(per_situation, bool) or not isinstance(per_situation, int) or per_situation < 1:
        raise ValueError(f"per_situation must be a whole number >= 1, got {per_situation!r}")
    if not scores:
        raise ValueError("no situations to pick from")
    s = np.array([x.score for x in scores], float)
    s = np.where(np.isfinite(s), s, np.nanmax(np.where(np.isfinite(s), s, 0)) + 1e3)
    jitter = rng.random(len(s)) * 1e-9
    out: list[dict] = []
    while len(out) < k:
        i = int(np.argmax(s + jitter))
        out += [scores[i].condition for _ in range(min(per_situation, k - len(out)))]
        s[i] *= repeat_discount
    return out


def pick_uniform(space: Sequence[Mapping], k: int, *, rng: np.random.Generator) -> list[dict]:
    """``k`` conditions drawn uniformly at random (with replacement) from ``space``."""
    if k < 0:
        raise ValueError(f"k must be >= 0, got {k!r}")
    if not space:
        raise ValueError("no conditions to draw from")
    return [{kk: v for kk, v in space[int(i)].items() if kk != "viscosity"}
            for i in rng.integers(0, len(space), size=k)]


def keys_of(space: Iterable[Mapping]) -> list[tuple[str, int, int]]:
    """Situation keys of conditions, in order, without repeats."""
    seen: dict = {}
    for c in space:
        seen.setdefault(situation_key(c), None)
    return list(seen)
