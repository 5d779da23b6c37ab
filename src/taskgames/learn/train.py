"""Train a model from demo files: what ``taskgames learn`` runs."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

from taskgames.learn.base import DynamicalSystem
from taskgames.learn.demos import Demo, load_demos
from taskgames.learn.ds import ExtGMM, GeoGMM, ThGMM
from taskgames.learn.seds import SEDS
from taskgames.learn.stable_ext import StableExtGMM

log = logging.getLogger(__name__)

MODEL_NAMES: dict[str, type[DynamicalSystem]] = {
    "geo": GeoGMM,
    "ext": ExtGMM,
    "th": ThGMM,
    "stable-ext": StableExtGMM,
    "seds": SEDS,
}


def make_model(name: str, **params) -> DynamicalSystem:
    """Instantiate a model by its CLI name with the given constructor parameters."""
    if name not in MODEL_NAMES:
        raise ValueError(f"model must be one of {', '.join(MODEL_NAMES)}, got {name!r}")
    return MODEL_NAMES[name](**params)


def fit_demos(model: DynamicalSystem, demos: Sequence[Demo]) -> DynamicalSystem:
    """Fit ``model`` to a list of :class:`Demo` (features passed when the model takes them)."""
    if not demos:
        raise ValueError("no demonstrations to learn from")
    X = [d.X for d in demos]
    V = [d.X_dot for d in demos]
    R = [d.features for d in demos]
    names = list(demos[0].names)
    if model.uses_features or isinstance(model, ThGMM):
        if not names:
            raise ValueError(
                f"model {type(model).__name__} needs at least one feature; pass --features NAME"
            )
        return model.fit(X, V, features=R, feature_names=names)
    return model.fit(X, V)


def train_from_files(paths: Sequence[str | Path], model: str, features: Sequence[str],
                     out: str | Path, **params) -> tuple[DynamicalSystem, Path, int]:
    """Load demos, fit, save; returns (model, written path, number of demos)."""
    demos = load_demos(paths, features=features)
    m = fit_demos(make_model(model, **params), demos)
    path = m.save(out)
    log.info("trained %s on %d demos -> %s", type(m).__name__, len(demos), path)
    return m, path, len(demos)
