"""Pouring the right amount (paper IV-B): mug or bottle at one of four fill levels.

The amount to pour is the particle count of the lowest fill level (20 in the paper).
"""

from __future__ import annotations

import numpy as np

from taskgames.games.base import Game
from taskgames.sim.containers import CONTAINERS
from taskgames.sim.kitchen import Kitchen

FILL_LEVELS = {1: 20, 2: 40, 3: 60, 4: 80}
"""Particles in the container at each fill level."""
VISCOSITY = 4
"""A medium mix for the whole game; the conditions here are container and fill level."""


class PourAmount(Game):
    name = "pour-amount"
    title = "Pour the right amount"
    instructions = (
        "Grasp the container.",
        "Move it over the pancake maker.",
        "Tilt it and pour exactly the amount shown onto the pancake maker.",
        "Put the container back on the table where it was.",
    )

    def __init__(self, *, trials_per_container: int = 40, target: int | None = None):
        self.trials_per_container = trials_per_container
        self.target = FILL_LEVELS[1] if target is None else int(target)
        if not 1 <= self.target <= FILL_LEVELS[4]:
            raise ValueError(f"target must be 1..{FILL_LEVELS[4]} particles, got {target!r}")

    def conditions(self) -> list[dict]:
        per_level = self.trials_per_container // len(FILL_LEVELS)
        return [
            {"viscosity": VISCOSITY, "container": c, "fill_level": lv}
            for c in ("mug", "bottle")
            for lv in FILL_LEVELS
            for _ in range(per_level)
        ]

    def check_condition(self, condition: dict) -> dict:
        unknown = set(condition) - {"viscosity", "container", "fill_level"}
        if unknown:
            raise ValueError(
                f"unknown condition keys {sorted(unknown)} for {self.name}; "
                "it takes container (mug|bottle) and fill_level (1..4)"
            )
        c = condition.get("container")
        if c not in CONTAINERS:
            raise ValueError(f"container must be one of {sorted(CONTAINERS)}, got {c!r}")
        lv = condition.get("fill_level")
        if lv not in FILL_LEVELS:
            raise ValueError(f"fill level must be 1..4, got {lv!r}")
        return {"viscosity": int(condition.get("viscosity", VISCOSITY)), "container": c,
                "fill_level": int(lv)}

    def make_kitchen(self, condition: dict, *, rng: np.random.Generator) -> Kitchen:
        c = self.check_condition(condition)
        return Kitchen(container=c["container"], n_particles=FILL_LEVELS[c["fill_level"]],
                       viscosity=c["viscosity"], rng=rng)

    def target_amount(self, condition: dict) -> int:
        return self.target

    def score(self, counts: dict, condition: dict) -> dict:
        err = counts["on_maker"] - self.target
        points = max(0, 100 - 10 * abs(err) - 10 * counts["spilled"])
        return {**counts, "target": self.target, "error": err, "points": points}
