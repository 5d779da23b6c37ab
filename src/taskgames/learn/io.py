"""Model files: :func:`load_model` reads any model written by ``Model.save`` (format in base.py)."""

from __future__ import annotations

import numpy as np

from taskgames.learn.base import FORMAT, DynamicalSystem
from taskgames.learn.ds import ExtGMM, GeoGMM, ThGMM
from taskgames.learn.seds import SEDS
from taskgames.learn.stable_ext import StableExtGMM

MODELS: dict[str, type[DynamicalSystem]] = {
    "GeoGMM": GeoGMM,
    "ExtGMM": ExtGMM,
    "ThGMM": ThGMM,
    "SEDS": SEDS,
    "StableExtGMM": StableExtGMM,
}


def load_model(path) -> DynamicalSystem:
    """Load a model file and return an instance of the class that wrote it."""
    with np.load(path, allow_pickle=False) as data:
        if "format" not in data or str(data["format"]) != FORMAT:
            raise ValueError(f"{path} is not a taskgames.learn model file (no 'format' key)")
        name = str(data["class_name"])
    if name not in MODELS:
        raise ValueError(f"{path} holds unknown model class {name!r}; known: {sorted(MODELS)}")
    return MODELS[name].load(path)
