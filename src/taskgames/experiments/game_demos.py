"""From game episodes to demonstrations (ξ, ρ, ξ̇) and fitted action models (learn-from-games).

Selection goes through the query layer: one Prolog query over the knowledge base
(:data:`SEGMENT_QUERY`) finds, per pour-amount episode, the interval where the container is held
by the hand, above the pancake maker and tilted more than 5° — the pouring segment. In Python
the segment is then resampled at :data:`RATE` Hz:

* ξ = (y, z, θ): the container's origin (bottom centre) relative to the maker's base centre
  along the pouring direction (y) and up (z), in metres, and its tilt θ (rad). x is left out: a
  player pours in the y–z plane through the maker's axis (x varies by a few mm of noise), so the
  state stays three-dimensional and the mixture small.
* ρ = (poured / target,): particles that have *left the container* since the segment began,
  divided by the game's target. The count on the maker (``rho_maker`` in the demo files) lags
  the decision by the fall time and the stream in flight: in the recorded demonstrations the
  players start to tilt back before the first particle lands, so an on-maker feature carries no
  information about when to stop. Normalising by the target lets the same model be asked for
  other targets. Two more features may be chosen (``features=``): ``rate``, the particles that
  left in the last :data:`RATE_WINDOW` s per second, divided by the target (what the players
  watch: their stop rule is "left + rate × reaction ≥ target"), and ``fill``, the initial fill
  (particles / 80; the robot knows what it holds from the weight).
* ξ̇ from the resampled, smoothed states (``np.gradient``), as a motion-capture system would.

One ExtGMM (eq. 9) and one GeoGMM are fitted per container (mug, bottle): a bottle's neck changes
the angle at which the mix runs, and the games play both.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from taskgames.experiments.game_samples import (
    RATE,
    VELOCITY_LEAD,
    along_path,
    lead_velocity,
    relative_state,
)
from taskgames.learn.ds import ExtGMM, GeoGMM
from taskgames.timeline.states import tilt_angle

log = logging.getLogger(__name__)

SEGMENT_TILT = math.pi / 36
"""Tilt (rad) above which the container counts as pouring (5°)."""
SEGMENT_QUERY = (
    "timeline_info(TL, 'pour-amount', Cond), member(container=C, Cond), "
    "holds_tt(held(hand, C), I1, TL), holds_tt(above(C, pancake_maker), I2, TL), "
    "interval_intersection(I1, I2, I12), holds_tt(tilted(C, pi/36), I3, TL), "
    "interval_intersection(I12, I3, I)"
)
"""The Prolog query that selects the pouring segment of every pour-amount demonstration."""
SMOOTH = 3
"""Moving-average samples on ξ before differentiating: the logs hold states within 2.3° and
1.5 mm, so raw differences are noisy; a longer average would smear the players' quick tilt-back
into a slow one, and the robot would learn to react late."""
STATE_NAMES = ("y", "z", "theta")
FULL = 80
"""Particles of the fullest fill level (normalises the optional fill feature)."""
RATE_WINDOW = 0.2
"""Window of the pour-rate feature (s), the players' own."""
FEATURES = ("poured", "rate", "fill", "remaining", "reserve")
"""Features that can be learned from: poured / target, rate / target (1/s), fill / 80,
remaining = particles still in the container / target, reserve = min(1, remaining)."""
DEFAULT_FEATURES = ("poured", "rate", "reserve")


def check_features(features) -> tuple[str, ...]:
    """Validate a feature selection; ``poured`` must come first."""
    f = tuple(features)
    if not f or f[0] != "poured" or any(x not in FEATURES for x in f) or len(set(f)) != len(f):
        raise ValueError(f"features must start with 'poured' and use each of {FEATURES} at most "
                         f"once, got {f!r}")
    return f


def feature_columns(names, *, poured, rate, n_particles: int, target: int) -> np.ndarray:
    """ρ from particle counts, the one definition the demonstrations and the robot's sensor share.

    poured, rate : float or ndarray (n,)
        Particles that have left the container, and particles per second leaving it.
    Returns ndarray, shape ``poured.shape + (len(names),)``.
    """
    poured = np.asarray(poured, float)
    remaining = (n_particles - poured) / target
    cols = {"poured": lambda: poured / target,
            "rate": lambda: np.asarray(rate, float) / target,
            "fill": lambda: np.full(poured.shape, n_particles / FULL),
            "remaining": lambda: remaining,
            "reserve": lambda: np.minimum(1.0, remaining)}
    return np.stack([cols[n]() for n in check_features(names)], axis=-1)


def pour_rate(t: np.ndarray, poured: np.ndarray, window: float = RATE_WINDOW) -> np.ndarray:
    """Particles per second that left over the last ``window`` s, at every sample (n,)."""
    before = np.interp(t - window, t, poured, left=poured[0])
    return (poured - before) / window
CONTAINER_NAMES = ("mug", "bottle")


@dataclass(frozen=True)
class GameDemo:
    """One demonstration from one episode.

    t : ndarray (n,); X : ndarray (n, 3) ξ = (y, z, θ); X_dot : ndarray (n, 3);
    poured, on_maker : ndarray (n,) particle counts since the segment began;
    """

    episode_id: str
    player: str
    container: str
    fill_level: int
    n_particles: int
    target: int
    interval: tuple[float, float]
    t: np.ndarray
    X: np.ndarray
    X_dot: np.ndarray
    poured: np.ndarray
    on_maker: np.ndarray

    @property
    def human(self) -> bool:
        return self.player.startswith("web:")

    def features(self, names=DEFAULT_FEATURES) -> np.ndarray:
        """ρ, shape (n, len(names)), columns as :data:`FEATURES` describes."""
        return feature_columns(names, poured=self.poured, rate=pour_rate(self.t, self.poured),
                               n_particles=self.n_particles, target=self.target)


def select_segments(store, *, game: str = "pour-amount", timeout: float = 60.0):
    """Run :data:`SEGMENT_QUERY`; returns (kb, {episode id: (container, (b, e))}).

    Several answers for one episode (a player who tilted twice) keep the longest interval.
    """
    from taskgames.kb import KnowledgeBase

    kb = KnowledgeBase.from_store(store, where={"game": game}, timelines=True)
    if not kb.timelines:
        raise ValueError(f"no complete {game!r} episodes in {store}; record some with "
                         f"`taskgames collect --game {game} --store {store}`")
    out: dict[str, tuple[str, tuple[float, float]]] = {}
    for a in kb.query(SEGMENT_QUERY, timeout=timeout):
        b, e = float(a["I"][0]), float(a["I"][1])
        old = out.get(a["TL"])
        if old is None or e - b > old[1][1] - old[1][0]:
            out[a["TL"]] = (str(a["C"]), (b, e))
    return kb, out


def _hold(times: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Sample-and-hold ``values`` (rows at ``times``) at the times ``at``."""
    i = np.clip(np.searchsorted(times, at, side="right") - 1, 0, len(times) - 1)
    return values[i]


def _smooth(X: np.ndarray, k: int) -> np.ndarray:
    if k <= 1:
        return X
    pad = k // 2
    Xp = np.pad(X, ((pad, pad), (0, 0)), mode="edge")
    kernel = np.ones(k) / k
    return np.column_stack([np.convolve(Xp[:, j], kernel, mode="valid")
                            for j in range(X.shape[1])])


def demo_from_timeline(tl, container: str, interval: tuple[float, float], *,
                       rate: float = RATE, smooth: int = SMOOTH) -> GameDemo:
    """The demonstration of one selected segment of a timeline (see the module docstring)."""
    from taskgames.sim.kitchen import MAKER_POS

    b, e = interval
    n = max(int(math.floor((e - b) * rate)) + 1, 3)
    t = b + np.arange(n) / rate
    rows = tl._rows(container, b, e)  # the states covering [b, e], as simulator_value_tt
    st = tl.states
    times = st.time[rows]
    pos = st.arrays.take("pos", rows).astype(np.float64)
    quat = st.arrays.take("quat", rows).astype(np.float64)
    p = _hold(times, pos, t) - MAKER_POS
    theta = _hold(times, tilt_angle(quat), t)
    X = _smooth(np.column_stack([p[:, 1], p[:, 2], theta]), smooth)
    X_dot = np.gradient(X, t, axis=0)
    loc = tl.locations
    in_c = loc.regions[container].sum(axis=1)
    on_m = loc.regions["pancake_maker"].sum(axis=1)
    in_c_t = _hold(loc.grid, in_c, t).astype(float)
    on_m_t = _hold(loc.grid, on_m, t).astype(float)
    # A particle that bounces back into the container has still been poured once.
    poured = np.maximum.accumulate(in_c_t[0] - in_c_t)
    on_maker = np.maximum.accumulate(on_m_t - on_m_t[0])
    meta = tl.meta
    cond = meta.get("condition") or {}
    target = int((meta.get("score") or {}).get("target") or 20)
    return GameDemo(
        episode_id=tl.id, player=str(meta.get("player", "")), container=container,
        fill_level=int(cond.get("fill_level") or 0), n_particles=int(len(loc.particles)),
        target=target, interval=(float(b), float(e)), t=t - b, X=X, X_dot=X_dot,
        poured=poured, on_maker=on_maker)


def game_demos(store, *, game: str = "pour-amount", smooth: int = SMOOTH
               ) -> tuple[list[GameDemo], str]:
    """All demonstrations of a store; returns (demos, the Prolog query used)."""
    kb, segments = select_segments(store, game=game)
    demos = []
    for eid in sorted(segments):
        c, iv = segments[eid]
        demos.append(demo_from_timeline(kb.timelines[eid], c, iv, smooth=smooth))
    missing = sorted(set(kb.timelines) - set(segments))
    if missing:
        log.info("%d episode(s) without a pouring segment: %s", len(missing), missing[:5])
    return demos, SEGMENT_QUERY


@dataclass
class LearnedModels:
    """Fitted models per container and what they were learned from."""

    ext: dict[str, ExtGMM] = field(default_factory=dict)
    geo: dict[str, GeoGMM] = field(default_factory=dict)
    demos: list[GameDemo] = field(default_factory=list)
    query: str = SEGMENT_QUERY
    features: tuple[str, ...] = DEFAULT_FEATURES
    paths: dict[str, str] = field(default_factory=dict)
    starts: dict[str, np.ndarray] = field(default_factory=dict)
    """Mean first state ξ0 of each container's demonstrations, shape (3,)."""
    bounds: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    """Lowest and highest ξ of each container's demonstrations (the region the models know)."""
    feature_bounds: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    """Lowest and highest ρ of each container's demonstrations."""

    player_counts: dict[str, int] = field(default_factory=dict)

    def players(self) -> dict[str, int]:
        if not self.demos:
            return dict(self.player_counts)
        out: dict[str, int] = {}
        for d in self.demos:
            kind = "human (web)" if d.human else f"simulated ({d.player})"
            out[kind] = out.get(kind, 0) + 1
        return out

    def start_state(self, container: str) -> np.ndarray:
        """Mean first state ξ0 of the container's demonstrations, shape (3,)."""
        return np.asarray(self.starts[container], float)

    def summary(self) -> dict:
        per = {}
        for c in self.ext:
            ds = [d for d in self.demos if d.container == c]
            per[c] = {
                "demos": len(ds),
                "samples": int(sum(len(d.t) for d in ds)),
                "fill_levels": sorted({d.fill_level for d in ds}),
                "start_state": self.start_state(c).tolist(),
                "bounds": [np.asarray(b).tolist() for b in self.bounds[c]],
                "feature_bounds": [np.asarray(b).tolist() for b in self.feature_bounds[c]],
                "poured_in_demos": [int(d.poured[-1]) for d in ds],
                "ext_components": int(self.ext[c].n_components),
                "geo_components": int(self.geo[c].n_components),
            }
        return {"query": self.query, "state": list(STATE_NAMES),
                "features": list(self.features),
                "rate_hz": RATE, "players": self.players(), "containers": per,
                "episodes": [d.episode_id for d in self.demos], "files": self.paths}


N_COMPONENTS = 12
"""Mixture components per model: the pour has about a dozen distinct regimes per container
(tilting up, creeping up to the pouring angle, pouring, tilting back, at four fill levels);
with 8 the tilt-back was blurred into the creep."""


def fit_game_models(demos: list[GameDemo], *, n_components: int = N_COMPONENTS,
                    features=DEFAULT_FEATURES, seed: int = 0,
                    lead: float = VELOCITY_LEAD) -> LearnedModels:
    """ExtGMM (ξ, ρ) and GeoGMM (ξ) per container from the same demonstrations."""
    features = check_features(features)
    res = LearnedModels(demos=list(demos), features=features)
    for c in CONTAINER_NAMES:
        ds = [d for d in demos if d.container == c]
        if not ds:
            continue
        X, V, R = zip(*(along_path(relative_state(d.X), lead_velocity(d.X_dot, lead),
                                   d.features(features)) for d in ds), strict=True)
        X, V, R = list(X), list(V), list(R)
        k = min(n_components, max(1, sum(len(x) for x in X) // 40))
        names = list(features)
        res.ext[c] = ExtGMM(n_components=k, random_state=seed).fit(X, V, features=R,
                                                                   feature_names=names)
        res.geo[c] = GeoGMM(n_components=k, random_state=seed).fit(X, V)
        res.starts[c] = np.mean([d.X[0] for d in ds], axis=0)
        allx, allr = np.concatenate(X), np.concatenate(R)
        res.bounds[c] = (allx.min(axis=0), allx.max(axis=0))
        res.feature_bounds[c] = (allr.min(axis=0), allr.max(axis=0))
    if not res.ext:
        raise ValueError("no demonstrations to learn from (no pouring segments found)")
    return res


def save_models(models: LearnedModels, out) -> Path:
    """Write ``ext_<container>.npz``, ``geo_<container>.npz``, ``demos.npz`` and
    ``summary.json`` into ``out``; returns the summary path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for c in models.ext:
        models.paths[f"ext_{c}"] = str(models.ext[c].save(out / f"ext_{c}.npz"))
        models.paths[f"geo_{c}"] = str(models.geo[c].save(out / f"geo_{c}.npz"))
    # Demo file in the learn.demos column layout, so `taskgames learn --demos` reads it too.
    ds = models.demos
    cols = {"demo": np.concatenate([np.full(len(d.t), i) for i, d in enumerate(ds)]),
            "t": np.concatenate([d.t for d in ds])}
    for j, name in enumerate(STATE_NAMES):
        cols[f"x_{name}"] = np.concatenate([d.X[:, j] for d in ds])
        cols[f"xdot_{name}"] = np.concatenate([d.X_dot[:, j] for d in ds])
    cols["poured_fraction"] = np.concatenate([d.poured / d.target for d in ds])
    cols["rho_maker"] = np.concatenate([d.on_maker / d.target for d in ds])
    cols["fill"] = np.concatenate([np.full(len(d.t), d.n_particles / FULL) for d in ds])
    cols["rate"] = np.concatenate([pour_rate(d.t, d.poured) / d.target for d in ds])
    np.savez(out / "demos.npz", **cols)
    models.paths["demos"] = str(out / "demos.npz")
    path = out / "summary.json"
    path.write_text(json.dumps(models.summary(), indent=2))
    return path


def load_models(out) -> LearnedModels:
    """Read back what :func:`save_models` wrote (models only; ``demos`` stays empty)."""
    from taskgames.learn import load_model

    out = Path(out)
    summary = json.loads((out / "summary.json").read_text())
    res = LearnedModels(query=summary["query"], features=tuple(summary["features"]))
    for c, info in summary["containers"].items():
        res.ext[c] = load_model(out / f"ext_{c}.npz")
        res.geo[c] = load_model(out / f"geo_{c}.npz")
        res.starts[c] = np.array(info["start_state"])
        res.bounds[c] = (np.array(info["bounds"][0]), np.array(info["bounds"][1]))
        if "feature_bounds" in info:
            res.feature_bounds[c] = (np.array(info["feature_bounds"][0]),
                                     np.array(info["feature_bounds"][1]))
    res.paths = summary.get("files", {})
    res.player_counts = summary.get("players", {})
    return res


def learn_from_games(store, *, game: str = "pour-amount", out=None,
                     n_components: int = N_COMPONENTS,
                     features=DEFAULT_FEATURES, seed: int = 0) -> LearnedModels:
    """Select the pouring segments (Prolog), build the demonstrations, fit and (with ``out``)
    save the models."""
    if game != "pour-amount":
        raise ValueError(f"learn-from-games learns pouring an amount; use --game pour-amount, "
                         f"got {game!r}")
    demos, _ = game_demos(store, game=game)
    models = fit_game_models(demos, n_components=n_components, features=features, seed=seed)
    if out is not None:
        save_models(models, out)
    return models
