"""Pouring without spilling (paper IV-A): 8 fluidity levels × 10 trials, level unknown."""

from __future__ import annotations

import numpy as np

from taskgames.games.base import Game
from taskgames.sim.kitchen import Kitchen
from taskgames.sim.liquid import VISCOSITY_LEVELS, check_viscosity

DEFAULT_PARTICLES = 64
"""Chosen from benchmarks/sim_speed.py: the scene runs at >= 2x real time on one core with the
monitors on (see the README's benchmark table)."""


class PourNoSpill(Game):
    name = "pour-no-spill"
    title = "Pour without spilling"
    instructions = (
        "Grasp the mug.",
        "Move it over the pancake maker.",
        "Tilt it so the pancake mix flows onto the pancake maker.",
        "Put the mug back on the table where it was.",
        "Do not spill any mix on the table.",
    )

    def __init__(self, *, n_particles: int = DEFAULT_PARTICLES, trials_per_level: int = 10):
        if n_particles < 1:
            raise ValueError(f"n_particles must be >= 1, got {n_particles!r}")
        self.n_particles = n_particles
        self.trials_per_level = trials_per_level

    def conditions(self) -> list[dict]:
        return [
            {"viscosity": level, "container": "mug", "fill_level": None}
            for level in VISCOSITY_LEVELS
            for _ in range(self.trials_per_level)
        ]

    def check_condition(self, condition: dict) -> dict:
        unknown = set(condition) - {"viscosity", "container", "fill_level"}
        if unknown:
            raise ValueError(
                f"unknown condition keys {sorted(unknown)} for {self.name}; "
                "it takes viscosity (1..8)"
            )
        if "viscosity" not in condition:
            raise ValueError(f"{self.name} needs a viscosity level 1..8 in its condition")
        if condition.get("container", "mug") != "mug":
            raise ValueError(f"{self.name} is played with the mug, got {condition['container']!r}")
        return {"viscosity": check_viscosity(condition["viscosity"]), "container": "mug",
                "fill_level": None}

    def make_kitchen(self, condition: dict, *, rng: np.random.Generator) -> Kitchen:
        c = self.check_condition(condition)
        return Kitchen(container="mug", n_particles=self.n_particles,
                       viscosity=c["viscosity"], rng=rng)

    def score(self, counts: dict, condition: dict) -> dict:
        # Everything poured and nothing spilled scores 100.
        n = self.n_particles
        points = round(100 * (counts["on_maker"] - 2 * counts["spilled"]) / n)
        return {**counts, "points": max(points, 0), "target": None}
