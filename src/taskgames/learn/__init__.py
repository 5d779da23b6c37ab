"""Learning stable dynamical systems with non-geometric features (GMM, GMR, SEDS).

Public API: :class:`GeoGMM`, :class:`ExtGMM`, :class:`ThGMM`, :class:`StableExtGMM`,
:class:`SEDS`, :class:`GMR`, :func:`fit_gmm`, :func:`load_model`, :func:`load_demos`, :class:`Demo`.
"""

from taskgames.learn.demos import Demo, load_demos
from taskgames.learn.ds import ExtGMM, GeoGMM, ThGMM
from taskgames.learn.gmm import fit_gmm
from taskgames.learn.gmr import GMR
from taskgames.learn.io import MODELS, load_model
from taskgames.learn.seds import SEDS
from taskgames.learn.stable_ext import StableExtGMM

__all__ = [
    "GeoGMM", "ExtGMM", "ThGMM", "StableExtGMM", "SEDS", "GMR", "fit_gmm", "load_model",
    "load_demos", "Demo", "MODELS",
]
