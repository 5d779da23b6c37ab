"""What every game has: instruction steps, a trial structure, a scene per trial and a score."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from taskgames.sim.kitchen import Kitchen


@dataclass(frozen=True)
class Trial:
    """One trial of a game session: its 0-based index and the condition it is played under."""

    index: int
    condition: dict = field(default_factory=dict)


class Game:
    """Base class of the games; subclasses set the class attributes and ``conditions``."""

    name: ClassVar[str]
    title: ClassVar[str]
    instructions: ClassVar[tuple[str, ...]]
    duration_limit: ClassVar[float] = 20.0
    """Seconds of simulated time after which a trial is ended as it stands."""

    def conditions(self) -> list[dict]:
        """Every condition of a full session (before shuffling), one per trial."""
        raise NotImplementedError

    def check_condition(self, condition: dict) -> dict:
        """Validate a condition dict; returns a normalised copy or raises ValueError."""
        raise NotImplementedError

    def trials(self, *, seed: int, n_trials: int | None = None) -> list[Trial]:
        """The session's trials in an order shuffled by ``seed``.

        With ``n_trials`` smaller than the full session, the conditions are taken round-robin
        over the shuffled full list so that every condition level is covered as evenly as
        possible.
        """
        conds = self.conditions()
        rng = np.random.default_rng(seed)
        order = rng.permutation(len(conds))
        full = [conds[i] for i in order]
        if n_trials is None:
            n_trials = len(full)
        if n_trials < 1:
            raise ValueError(f"trials must be >= 1, got {n_trials!r}")
        if n_trials < len(full):
            full = self._spread(full, n_trials)
        else:
            full = [full[i % len(full)] for i in range(n_trials)]
        return [Trial(index=i, condition=dict(c)) for i, c in enumerate(full)]

    def _spread(self, shuffled: list[dict], n: int) -> list[dict]:
        """Pick ``n`` conditions from a shuffled list, cycling through distinct conditions."""
        groups: dict[tuple, list[dict]] = {}
        for c in shuffled:
            groups.setdefault(tuple(sorted(c.items())), []).append(c)
        keys = sorted(groups, key=lambda k: shuffled.index(groups[k][0]))
        out, i = [], 0
        while len(out) < n:
            g = groups[keys[i % len(keys)]]
            j = i // len(keys)
            if j < len(g):
                out.append(g[j])
            i += 1
        return out

    def make_kitchen(self, condition: dict, *, rng: np.random.Generator) -> Kitchen:
        """Build the scene for a condition."""
        raise NotImplementedError

    def target_amount(self, condition: dict) -> int | None:
        """Particles to pour onto the maker, or None when the goal is to pour everything."""
        return None

    def score(self, counts: dict, condition: dict) -> dict:
        """The trial's score from the final particle counts (see ``Kitchen.particle_counts``)."""
        raise NotImplementedError
