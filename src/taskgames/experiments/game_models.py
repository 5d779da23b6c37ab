"""The models learned from the games per container, fitted, saved and read back."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from taskgames.experiments.game_extraction import CONTAINER_NAMES, STATE_NAMES, GameDemo
from taskgames.experiments.game_features import (
    DEFAULT_FEATURES,
    FULL,
    check_features,
    pour_rate,
)
from taskgames.experiments.game_samples import (
    RATE,
    VELOCITY_LEAD,
    along_path,
    lead_velocity,
    relative_state,
)
from taskgames.experiments.game_selection import SEGMENT_QUERY
from taskgames.learn.ds import ExtGMM, GeoGMM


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
        """Demonstrations per kind of player: human (web) or simulated (name)."""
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
        """What was learned, JSON-ready.

        Query, state names, features and per container the demos, bounds and components.
        """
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
                "ext_members": len(getattr(self.ext[c], "members", [None])),
                "geo_components": int(self.geo[c].n_components),
            }
        return {"query": self.query, "state": list(STATE_NAMES),
                "features": list(self.features),
                "rate_hz": RATE, "players": self.players(), "containers": per,
                "episodes": [d.episode_id for d in self.demos], "files": self.paths}


class AveragedExtGMM:
    """The mean of the regressions of several ExtGMMs fitted with different EM seeds.

    ξ̇ = (1/M) Σ_m E_m[ξ̇ | ξ, ρ]: an average of M velocity fields, not one pooled mixture
    (``n_fits``, which lets the components of all fits compete through their densities and
    blurred the stop). Averaging the predictions is bagging over EM's local optima: where one
    fit has a spurious rest point (a mode "came to rest" where the others pour on) the others
    outvote it, and the stop lands near the fits' common time.

    Stability: ExtGMM carries no guarantee (docs/pour_amount_robot.md §3), and what the pour
    relies on is kept: the average of bounded fields is bounded, it is 0 wherever every member
    is, ``BoundedPolicy`` clips it like any model, and if every member had a common Lyapunov
    function V (∇V·f_m < 0) the convex combination would have it too (∇V·f̄ = mean of the
    negatives).

    Parameters
    ----------
    members : list of ExtGMM
        Fitted on the same samples; same state and feature dimensions.
    """

    uses_features = True

    def __init__(self, members: list[ExtGMM]) -> None:
        if not members:
            raise ValueError("an average needs at least one fitted ExtGMM")
        dims = {(int(m.n_dims_), int(m.n_features_)) for m in members}
        if len(dims) != 1:
            raise ValueError(f"members differ in (state, feature) dimensions: {sorted(dims)}")
        self.members = list(members)
        first = self.members[0]
        self.n_dims_, self.n_features_ = first.n_dims_, first.n_features_
        self.feature_names_ = first.feature_names_
        self.n_components = int(first.n_components)
        """Components per member."""
        # The pooled mixture (priors / M): its density is the members' mean density, which is
        # what the novelty score (active.scoring.rho_marginal) and the pour cache's hash read.
        m = len(self.members)
        self.priors_ = np.concatenate([np.asarray(x.priors_) for x in self.members]) / m
        self.means_ = np.concatenate([np.asarray(x.means_) for x in self.members])
        self.covariances_ = np.concatenate([np.asarray(x.covariances_) for x in self.members])

    def velocity(self, x: np.ndarray, rho: np.ndarray | None = None) -> np.ndarray:
        """Mean of the members' ξ̇ at one state: x (n_dims,), rho (n_features,) → (n_dims,)."""
        return np.mean([mm.velocity(x, rho) for mm in self.members], axis=0)

    def predict(self, X, features=None) -> np.ndarray:
        """Mean of the members' ξ̇: X (n, n_dims), features (n, n_features) → (n, n_dims)."""
        return np.mean([mm.predict(X, features) for mm in self.members], axis=0)

    def save(self, path) -> Path:
        """Write the members as ``<stem>_m<i>.npz`` beside ``path``; returns the first one's
        path (each is a plain ExtGMM file, ``learn.load_model`` reads it).
        """
        path = Path(path)
        stem = path.name[:-4] if path.name.endswith(".npz") else path.name
        paths = [mm.save(path.with_name(f"{stem}_m{i}.npz")) for i, mm in enumerate(self.members)]
        return paths[0]


N_COMPONENTS = 12
"""Mixture components per model: the pour has about a dozen distinct regimes per container
(tilting up, creeping up to the pouring angle, pouring, tilting back, at four fill levels);
with 8 the tilt-back was blurred into the creep."""


def fit_game_models(demos: list[GameDemo], *, n_components: int = N_COMPONENTS,
                    features=DEFAULT_FEATURES, seed: int = 0,
                    lead: float = VELOCITY_LEAD, n_average: int = 1) -> LearnedModels:
    """ExtGMM (ξ, ρ) and GeoGMM (ξ) per container from the same demonstrations.

    ``n_average`` > 1: the ExtGMM is an :class:`AveragedExtGMM` of that many fits with the EM
    seeds ``seed * n_average + i`` (i < n_average: other model seeds get disjoint members);
    1 (the default) is the single fit with ``seed``. The GeoGMM is one fit either way.
    """
    features = check_features(features)
    if isinstance(n_average, bool) or not isinstance(n_average, int) or n_average < 1:
        raise ValueError(f"n_average must be a whole number >= 1, got {n_average!r}")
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
        try:
            if n_average == 1:
                res.ext[c] = ExtGMM(n_components=k, random_state=seed).fit(
                    X, V, features=R, feature_names=names)
            else:
                res.ext[c] = AveragedExtGMM([
                    ExtGMM(n_components=k, random_state=seed * n_average + i).fit(
                        X, V, features=R, feature_names=names) for i in range(n_average)])
        except ValueError as exc:
            if "constant" not in str(exc):
                raise
            # E.g. `empty` without a pour that emptied the container (no fill level 1).
            raise ValueError(f"cannot learn from the {c} demonstrations: {exc} (features "
                             f"{','.join(names)}; record every fill level, or choose other "
                             "features, e.g. poured,rate)") from exc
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
    ``summary.json`` into ``out``; returns the summary path.
    """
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
        n_members = int(info.get("ext_members", 1))
        if n_members > 1:  # an AveragedExtGMM, saved as its members
            res.ext[c] = AveragedExtGMM([load_model(out / f"ext_{c}_m{i}.npz")
                                         for i in range(n_members)])
        else:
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
