"""Where is the robot weak? Scores for candidate pour-amount situations.

A *situation* is one condition of the pour-amount game as the robot meets it: (container, fill
level, target). Two kinds of evidence score it, both documented in docs/pour_amount_robot.md §6:

* **Measured error, where the robot has tried it**: ``|poured − target| / tol``. 1 or more is a
  miss (outside ±``tol`` particles); a hit near the edge of the band scores close to 1, an exact
  pour 0.
* **Novelty, everywhere**: how far the situation lies from the demonstrations, read from the
  learned mixture itself. The robot starts every pour at the same state (the demonstrations'
  mean first ξ), so the start state cannot tell situations apart; what differs is the ρ the
  robot will see while it pours. For a situation we lay out its *nominal feature path*: ρ in
  the model's features (e.g. poured / target, rate / target, empty) while ``poured`` goes from
  0 to the target at the
  container's typical stream (the demonstrations' median rate while pouring), and take the mean
  log density of the ExtGMM's marginal over ρ along it. Novelty = (the same for the conditions
  that were demonstrated, median) − (this situation's), in nats: about 0 for a situation like
  the demonstrations, large where the mixture has no mass (a target of 10 doubles rate/target;
  30 from a mug of 40 runs short of reserve half-way, which no pour of 20 did).

Novelty is unbounded (a reserve path the demonstrations never took lies 10⁴–10⁵ nats below
theirs: the mixture's components are narrow in ρ), so it enters the score saturated,
``u = min(max(novelty, 0), NOVELTY_CAP) / NOVELTY_CAP`` in [0, 1]. The score of a situation is
``measured + novelty_weight · u`` when it was tried (one pour is a noisy measurement: single
pours move by 2–4 particles with small changes, so a hit far from the demonstrations still
deserves a demonstration, but a measured miss always ranks above it) and ``1 + u`` when it was
not (a miss is assumed until tried).

Disagreement between models fitted on bootstrap resamples was considered and left out: the
robot's error is a property of a closed-loop pour, so every resampled model would need its own
simulated pours per situation (seconds of CPU each), while the mixture density costs
microseconds.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from taskgames.experiments.game_demos import (
    DEFAULT_FEATURES,
    GameDemo,
    LearnedModels,
    feature_columns,
    pour_rate,
)
from taskgames.games.pour_amount import FILL_LEVELS
from taskgames.learn.gmm import gmm_log_likelihood

TOL = 3
"""Particles either side of the target that count as a good pour."""
NOVELTY_WEIGHT = 0.5
"""Weight of the novelty (nats) next to the measured error (in units of ``TOL``)."""
NOVELTY_CAP = 10.0
"""Nats of novelty at which a situation counts as wholly unfamiliar."""
PATH_POINTS = 21
"""Points of the nominal feature path."""

Key = tuple[str, int, int]
"""A situation: (container, fill level, target)."""


def situation_key(condition: Mapping) -> Key:
    """(container, fill level, target) of a condition dict (target 20 when it has none)."""
    return (str(condition["container"]), int(condition["fill_level"]),
            int(condition.get("target", 20)))


@dataclass(frozen=True)
class SituationScore:
    """How weak the robot is in one situation (see the module docstring)."""

    key: Key
    tried: bool
    error: float | None
    """Mean signed error (particles) of the robot's pours there; None when not tried."""
    novelty: float
    """Nats below the demonstrations' familiarity (≈0 like them, > 0 less familiar)."""
    score: float

    @property
    def condition(self) -> dict:
        """The situation as a game condition: container, fill_level and target."""
        c, lv, tg = self.key
        return {"container": c, "fill_level": lv, "target": tg}


def rho_marginal(model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The fitted mixture's marginal over ρ: (priors (K,), means (K, f), covariances (K, f, f)).

    The joint of an ExtGMM is (ξ, ρ, ξ̇); ρ are the columns ``n_dims_ .. n_dims_ + n_features_``.
    """
    d, f = int(model.n_dims_), int(model.n_features_)
    if f < 1:
        raise ValueError(f"{type(model).__name__} has no features; novelty needs an ExtGMM")
    idx = np.arange(d, d + f)
    return (np.asarray(model.priors_), np.asarray(model.means_)[:, idx],
            np.asarray(model.covariances_)[:, idx][:, :, idx])


def typical_rate(demos: Sequence[GameDemo]) -> float:
    """Median stream (particles/s) of the demonstrations while something was leaving."""
    rates = np.concatenate([pour_rate(d.t, d.poured) for d in demos]) if demos else np.zeros(0)
    rates = rates[rates > 0]
    if not rates.size:
        raise ValueError("the demonstrations never poured anything; no stream to go by")
    return float(np.median(rates))


def nominal_features(key: Key, *, rate: float, features=DEFAULT_FEATURES,
                     n_points: int = PATH_POINTS) -> np.ndarray:
    """ρ along the nominal pour of a situation, shape (n_points, len(features)).

    ``poured`` goes from 0 to the target at ``rate`` particles/s (0 at the very start).
    """
    _, lv, target = key
    poured = np.linspace(0.0, float(target), n_points)
    r = np.full(n_points, float(rate))
    r[0] = 0.0
    return feature_columns(features, poured=poured, rate=r, n_particles=FILL_LEVELS[lv],
                           target=target)


def familiarity(model, R: np.ndarray) -> float:
    """Mean log density of the feature rows R (n, f) under the model's ρ marginal (nats)."""
    return float(gmm_log_likelihood(np.atleast_2d(R), *rho_marginal(model)).mean())


class Novelty:
    """Novelty of situations for fitted models (see the module docstring).

    Parameters
    ----------
    models : LearnedModels
        Fitted per container, with their demonstrations (``models.demos``).
    """

    def __init__(self, models: LearnedModels) -> None:
        self.models = models
        self.rate: dict[str, float] = {}
        self.reference: dict[str, float] = {}
        for c in models.ext:
            ds = [d for d in models.demos if d.container == c]
            self.rate[c] = typical_rate(ds)
            seen = sorted({(c, d.fill_level, d.target) for d in ds if d.fill_level in FILL_LEVELS})
            self.reference[c] = float(np.median([self._familiarity(k) for k in seen]))

    def _familiarity(self, key: Key) -> float:
        c = key[0]
        R = nominal_features(key, rate=self.rate[c], features=self.models.features)
        return familiarity(self.models.ext[c], R)

    def __call__(self, key: Key) -> float:
        """Novelty of one situation (nats); +inf for a container without demonstrations."""
        if key[0] not in self.models.ext:
            return float("inf")
        return self.reference[key[0]] - self._familiarity(key)


def unfamiliarity(novelty: float, cap: float = NOVELTY_CAP) -> float:
    """Novelty (nats) saturated into [0, 1]: 0 as familiar as the demonstrations or more."""
    return float(min(max(novelty, 0.0), cap) / cap)


def score_situations(models: LearnedModels, keys: Iterable[Key],
                     errors: Mapping[Key, Sequence[float]] | None = None, *, tol: int = TOL,
                     novelty_weight: float = NOVELTY_WEIGHT) -> list[SituationScore]:
    """Score every situation in ``keys``, weakest first.

    Parameters
    ----------
    models : LearnedModels
    keys : iterable of (container, fill level, target)
    errors : mapping of key to signed errors (particles) of the robot's pours there, optional
    tol : int
        Particles either side of the target that count as good.
    novelty_weight : float

    Returns
    -------
    list of SituationScore, highest score first (ties in the order of ``keys``).
    """
    if tol < 1:
        raise ValueError(f"tol must be >= 1 particle, got {tol!r}")
    errors = errors or {}
    nov = Novelty(models)
    out = []
    for k in keys:
        k = (str(k[0]), int(k[1]), int(k[2]))
        n = nov(k)
        u = unfamiliarity(n)
        errs = errors.get(k) or ()
        if errs:
            e = float(np.mean(errs))
            s = float(np.mean(np.abs(errs))) / tol + novelty_weight * u
            out.append(SituationScore(k, True, e, n, s))
        else:
            out.append(SituationScore(k, False, None, n, 1.0 + u))
    order = sorted(range(len(out)), key=lambda i: -out[i].score)
    return [out[i] for i in order]
