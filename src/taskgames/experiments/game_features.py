"""The features ρ of the pour-amount demonstrations and of the robot's sensor (one definition).

See :mod:`taskgames.experiments.game_demos` for what each feature means and why.
"""

from __future__ import annotations

import reprlib

import numpy as np

FULL = 80
"""Particles of the fullest fill level (normalises the optional fill feature)."""
RATE_WINDOW = 0.2
"""Window of the pour-rate feature (s), the players' own."""
TOGO = 10.0
"""Particles still to go at which the ``togo`` feature saturates: farther from the target
every pour looks alike (the players decide to stop 3–8 particles before it)."""
FLOW = 20.0
"""Particles per second that the ``flow`` feature reads as 1 (the games' target over 1 s)."""
FEATURES = ("poured", "togo", "rate", "flow", "fill", "remaining", "reserve", "empty")
"""Features that can be learned from: poured / target, togo = min(target − poured, TOGO) /
TOGO, rate / target (1/s), flow = particles/s / FLOW, fill / 80, remaining = particles still in
the container / target, reserve = min(1, remaining), empty = 1 when the target is all the
container holds (empty it), else 0."""
PROGRESS = ("poured", "togo")
"""Features that may come first (the progress of the pour)."""
DEFAULT_FEATURES = ("poured", "rate", "empty")
ACTIVE_FEATURES = ("togo", "flow", "empty")
"""What active learning fits (docs/pour_amount_robot.md §6): features in particles, as the
players' stop rule is, so that a demonstration asked for at one target teaches the others. On
the demo's 40 pours of target 20 alone the fractions of the target do better (round 0: 33 and
31 of 36 against 31); once asked-for targets are in, these reach 34–36 of 36 where the
fractions stayed at 33–36 with the mug at 30 short by 3–6 in every run."""


def check_features(features) -> tuple[str, ...]:
    """Validate a feature selection; ``poured`` must come first."""
    f = tuple(features)
    if (not f or f[0] not in PROGRESS or any(x not in FEATURES for x in f)
            or len(set(f)) != len(f)):
        raise ValueError(f"features must start with one of {PROGRESS} and use each of "
                         f"{FEATURES} at most once, got {reprlib.repr(f)}")
    return f


def feature_columns(names, *, poured, rate, n_particles: int, target: int) -> np.ndarray:
    """ρ from particle counts, the one definition the demonstrations and the robot's sensor share.

    poured, rate : float or ndarray (n,)
        Particles that have left the container, and particles per second leaving it.
    Returns ndarray, shape ``poured.shape + (len(names),)``.
    """
    poured = np.asarray(poured, float)
    remaining = (n_particles - poured) / target
    # togo and flow are in particles, not fractions of the target: the players' stop rule
    # ("left + rate × reaction ≥ target") is, so a pour of 30 decides as one of 20 does.
    cols = {"poured": lambda: poured / target,
            "togo": lambda: np.minimum(target - poured, TOGO) / TOGO,
            "rate": lambda: np.asarray(rate, float) / target,
            "flow": lambda: np.asarray(rate, float) / FLOW,
            "fill": lambda: np.full(poured.shape, n_particles / FULL),
            "remaining": lambda: remaining,
            "reserve": lambda: np.minimum(1.0, remaining),
            # The players' own rule (players.scripted): a target of all it holds means "turn it
            # until it is empty", any other "turn back at the target", however few are left.
            "empty": lambda: np.full(poured.shape, float(target >= n_particles))}
    return np.stack([cols[n]() for n in check_features(names)], axis=-1)


def pour_rate(t: np.ndarray, poured: np.ndarray, window: float = RATE_WINDOW) -> np.ndarray:
    """Particles per second that left over the last ``window`` s, at every sample (n,)."""
    before = np.interp(t - window, t, poured, left=poured[0])
    return (poured - before) / window
