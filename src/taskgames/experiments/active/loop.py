"""Rounds of propose → collect → learn → evaluate, for the robot and for a uniform baseline.

:func:`run_active_learning` starts from the demonstrations in a store (the demo's 40 pour-amount
episodes), learns the ExtGMM per container (:mod:`taskgames.experiments.game_demos`), lets the
arm pour in every situation of the condition space (:func:`evaluate`), and then, round after
round, spends ``budget / rounds`` new episodes per strategy:

* ``active``: the weakest situations (:mod:`.scoring`, :func:`.proposals.pick_active`);
* ``uniform``: conditions drawn uniformly at random from the same space (the baseline).

The conditions go into the plan of the strategy's own store (``source="active-learning"`` or
``"uniform-baseline"``), the simulated player plays what the plan holds
(:mod:`.collecting`), the robot relearns from all demonstrations and pours again. Everything
random comes from the seed: the player's episodes, the mixture's EM, the particles of the
robot's pours, the baseline's draws and the active picks' tie-breaks; both strategies share a
seed's round 0 and its seeds for everything but what they choose to ask for.
"""

from __future__ import annotations

import logging
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from taskgames.experiments.active.collecting import DemoCache, collect_conditions
from taskgames.experiments.active.evaluation import Pour, evaluate, write_json
from taskgames.experiments.active.proposals import (
    TARGETS,
    condition_space,
    keys_of,
    pick_active,
    pick_uniform,
)
from taskgames.experiments.active.scoring import TOL, Key, score_situations
from taskgames.experiments.game_demos import (
    N_COMPONENTS,
    LearnedModels,
    fit_game_models,
)
from taskgames.experiments.game_features import ACTIVE_FEATURES

log = logging.getLogger(__name__)

STRATEGIES = ("active", "uniform")
PER_SITUATION = 2
"""Demonstrations asked per picked situation (one barely moves the mixture: §6 of the doc)."""
NEW_WEIGHT = 2
"""Times each new demonstration enters the fit (the same for both strategies)."""
SOURCES = {"active": "active-learning", "uniform": "uniform-baseline"}
"""The plan's ``source`` of each strategy's conditions."""


@dataclass
class RoundResult:
    """What one round of one strategy and seed measured."""

    strategy: str
    seed: int
    round: int
    episodes: int
    """New episodes collected so far (0 in round 0)."""
    pours: list[Pour]
    asked: list[dict] = field(default_factory=list)
    """The conditions this round asked for (played before the evaluation)."""

    def within(self, tol: int = TOL) -> int:
        """Number of pours within ``tol`` particles of their target."""
        return sum(abs(p.error) <= tol for p in self.pours)

    @property
    def accuracy(self) -> float:
        """Fraction of pours within ``TOL`` of their target (NaN without pours)."""
        return self.within() / len(self.pours) if self.pours else float("nan")

    @property
    def mean_abs_error(self) -> float:
        """Mean absolute error of the pours in particles (NaN without pours)."""
        return float(np.mean([abs(p.error) for p in self.pours])) if self.pours else float("nan")

    def errors(self) -> dict[Key, list[float]]:
        """The signed errors of the pours, grouped by situation key."""
        out: dict[Key, list[float]] = {}
        for p in self.pours:
            out.setdefault(p.key, []).append(float(p.error))
        return out

    def to_json(self) -> dict:
        """The round as a JSON-ready dict.

        Strategy, seed, round, episodes, accuracy and every pour's outcome.
        """
        return {"strategy": self.strategy, "seed": self.seed, "round": self.round,
                "episodes": self.episodes, "within": self.within(), "pours": len(self.pours),
                "accuracy": self.accuracy, "mean_abs_error": self.mean_abs_error,
                "asked": self.asked,
                "outcomes": [{"container": p.key[0], "fill_level": p.key[1], "target": p.key[2],
                              "poured": p.poured, "spilled": p.spilled, "ended": p.ended}
                             for p in self.pours]}


@dataclass
class ActiveLearningResult:
    """Every round of every strategy and seed; see :mod:`.result` for tables and plots."""

    rounds: list[RoundResult]
    budget: int
    n_rounds: int
    seeds: tuple[int, ...]
    keys: list[Key]
    rejected: list = field(default_factory=list)
    base_episodes: int = 0
    tol: int = TOL
    out: Path | None = None
    plot: Path | None = None

    def curve(self, strategy: str, seed: int) -> list[RoundResult]:
        """The rounds of one strategy and seed, in round order (the learning curve)."""
        return sorted((r for r in self.rounds if r.strategy == strategy and r.seed == seed),
                      key=lambda r: r.round)

    def to_json(self) -> dict:
        """The whole run as a JSON-ready dict.

        Budget, rounds, seeds, situations, rejected conditions and every round.
        """
        return {"budget": self.budget, "rounds": self.n_rounds, "seeds": list(self.seeds),
                "tol": self.tol, "base_episodes": self.base_episodes,
                "situations": [list(k) for k in self.keys],
                "rejected": [{"condition": r.condition, "reason": r.reason}
                             for r in self.rejected],
                "results": [r.to_json() for r in self.rounds]}


def run_active_learning(store, *, out, rounds: int = 4, budget: int = 16,
                        seeds=(0, 1, 2), strategies=STRATEGIES, targets=TARGETS,
                        containers=("mug", "bottle"), fill_levels=(1, 2, 3, 4),
                        player: str = "scripted", n_components: int = N_COMPONENTS,
                        features=ACTIVE_FEATURES, workers: int | None = None,
                        max_duration: float = 9.0, uniform_every_round: bool = True,
                        model_seed: int | None = None, per_situation: int = PER_SITUATION,
                        new_weight: int = NEW_WEIGHT, n_average: int = 1,
                        console=None) -> ActiveLearningResult:
    """Run the experiment (see the module docstring).

    Parameters
    ----------
    store : path
        Episode store with the starting pour-amount demonstrations (read only).
    out : path
        Folder for the strategies' stores (``stores/<strategy>-s<seed>``), ``active.json`` (after
        every round) and what :mod:`.result` writes.
    rounds : int
        Rounds of propose → collect → learn → evaluate per strategy and seed.
    budget : int
        New episodes per strategy and seed over all rounds (``budget // rounds`` a round).
    seeds : sequence of int
    features : tuple of str
        ρ of every fit (:data:`~taskgames.experiments.game_features.ACTIVE_FEATURES`: in
        particles, so that a demonstration at one target teaches the others).
    workers : int, optional
        Processes for the pours and the episodes (default: the CPU count).
    uniform_every_round : bool
        False: the baseline is evaluated after its last round only (it still collects every
        round); saves CPU where only its final accuracy is compared.
    model_seed : int, optional
        Seed of every EM fit and of the evaluation pours' particles for all runs (common random
        numbers: the runs then differ only in what was collected, and share one round 0);
        None: each run's own seed.
    per_situation : int
        Demonstrations asked per situation the active strategy picks (:func:`.pick_active`).
    new_weight : int
        Times each new demonstration (of either strategy) enters the fit: one new pour among
        40 barely moves the mixture (docs/pour_amount_robot.md §6).
    n_average : int
        ExtGMM fits (EM seeds) whose regressions are averaged per container
        (:class:`~taskgames.experiments.game_models.AveragedExtGMM`); 1: the single fit.

    Returns
    -------
    ActiveLearningResult
    """
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    console = console or Console()
    if rounds < 1 or budget < rounds:
        raise ValueError(f"need rounds >= 1 and a budget of at least one episode a round, got "
                         f"rounds={rounds}, budget={budget}")
    seeds = tuple(int(s) for s in seeds)
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct integers, got {seeds}")
    bad = sorted(set(strategies) - set(STRATEGIES))
    if bad:
        raise ValueError(f"unknown strategies {bad}; choose from {list(STRATEGIES)}")
    per_round = budget // rounds
    fit = partial(fit_game_models, n_components=n_components, features=features,
                  n_average=n_average)
    for name, v in (("per_situation", per_situation), ("new_weight", new_weight),
                    ("n_average", n_average)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{name} must be a whole number >= 1, got {v!r}")
    space, rejected = condition_space(targets=targets, containers=containers,
                                      fill_levels=fill_levels)
    if not space:
        reasons = "; ".join(sorted({r.reason for r in rejected})[:3])
        raise ValueError(f"no playable condition in the space ({reasons})")
    keys = keys_of(space)
    out = Path(out)
    stale = [out / "stores" / f"{st}-s{s}" for st in strategies for s in seeds
             if (out / "stores" / f"{st}-s{s}").exists()]
    if stale:
        raise ValueError(f"{stale[0]} is left from an earlier run (its plan and episodes would "
                         "be counted again); pass another --out or delete the stores folder "
                         "(the pours folder beside it keeps the pours made: a rerun with the "
                         "same settings pours only what is missing)")
    out.mkdir(parents=True, exist_ok=True)
    base = DemoCache()
    base_demos = base.update(store)
    res = ActiveLearningResult(rounds=[], budget=per_round * rounds, n_rounds=rounds,
                               seeds=seeds, keys=keys, rejected=rejected,
                               base_episodes=len(base_demos), out=out)
    console.print(f"{len(keys)} situations ({len(rejected)} combinations rejected); "
                  f"{len(base_demos)} demonstrations to start from; {per_round} episodes a "
                  f"round for {rounds} rounds, strategies {', '.join(strategies)}, seeds "
                  f"{', '.join(map(str, seeds))}")
    workers = workers or os.cpu_count() or 1
    evaluated = [st for st in strategies if st == "active" or uniform_every_round]
    steps = len({seed if model_seed is None else model_seed for seed in seeds}) + len(seeds) * (
        rounds * len(evaluated) + ("uniform" in strategies and not uniform_every_round))
    columns = ("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn())
    cache_dir = out / "pours"
    # With CPU short, what the comparison needs comes first: per seed the baseline's rounds
    # (its final accuracy is the goal) and the active rounds up to half the budget; the
    # active runs' later rounds after every seed has those. Each run's rounds stay in order.
    half = budget / 2

    def phase(st: str, rnd: int) -> int:
        return 0 if st == "uniform" or rnd * per_round <= half else 1

    steps_order = sorted(((st, seed, rnd) for st in strategies for seed in seeds
                          for rnd in range(1, rounds + 1)),
                         key=lambda t: (phase(t[0], t[2]), seeds.index(t[1]),
                                        t[0] != "uniform", t[2]))
    with ProcessPoolExecutor(max_workers=workers) as pool, \
            Progress(*columns, console=console) as bar:
        task = bar.add_task("active learning", total=steps)
        starts: dict[int, tuple[LearnedModels, list[Pour]]] = {}
        runs: dict[tuple[str, int], _Run] = {}
        for seed in seeds:
            ms = seed if model_seed is None else model_seed
            if ms not in starts:
                bar.update(task, description=f"seed {seed}: round 0 ({len(keys)} pours)")
                models0 = fit(base_demos, seed=ms)
                starts[ms] = models0, evaluate(models0, keys, seed=ms, pool=pool,
                                               max_duration=max_duration, cache_dir=cache_dir)
                bar.advance(task)
            models0, r0 = starts[ms]
            for strategy in strategies:
                first = RoundResult(strategy, seed, 0, 0, r0)
                res.rounds.append(first)
                runs[strategy, seed] = _Run(
                    rng=np.random.default_rng([seed, STRATEGIES.index(strategy)]),
                    store=out / "stores" / f"{strategy}-s{seed}", models=models0, last=first)
        for strategy, seed, rnd in steps_order:
            run = runs[strategy, seed]
            bar.update(task, description=f"seed {seed}: {strategy} round {rnd}")
            if strategy == "active":
                scores = score_situations(run.models, keys, run.last.errors())
                asked = pick_active(scores, per_round, rng=run.rng,
                                    per_situation=per_situation)
            else:
                asked = pick_uniform(space, per_round, rng=run.rng)
            run.asked += asked
            collect_conditions(run.store, asked, source=SOURCES[strategy], seed=seed,
                               player=player, pool=pool)
            new = run.cache.update(run.store)
            if strategy == "uniform" and not uniform_every_round and rnd < rounds:
                continue  # collected; evaluated after the last round
            ms = seed if model_seed is None else model_seed
            run.models = fit(base_demos + new * new_weight, seed=ms)
            pours = evaluate(run.models, keys, seed=ms, pool=pool,
                             max_duration=max_duration, cache_dir=cache_dir)
            run.last = RoundResult(strategy, seed, rnd, run.cache.n_episodes, pours,
                                   run.asked)
            run.asked = []
            res.rounds.append(run.last)
            write_json(out / "active.json", res.to_json())
            log.info("%s", round_text(run.last))
            bar.advance(task)
    res.rounds.sort(key=lambda r: (r.seed, STRATEGIES.index(r.strategy), r.round))
    write_json(out / "active.json", res.to_json())
    return res


@dataclass
class _Run:
    """Where one strategy's run for one seed stands between rounds."""

    rng: np.random.Generator
    store: Path
    models: LearnedModels
    last: RoundResult
    cache: DemoCache = field(default_factory=DemoCache)
    asked: list[dict] = field(default_factory=list)


def round_text(r: RoundResult, tol: int = TOL) -> str:
    """E.g. "active seed 0 round 2 (8 episodes): 34/36 within ±3, mean |error| 1.4"."""
    return (f"{r.strategy} seed {r.seed} round {r.round} ({r.episodes} episodes): "
            f"{r.within(tol)}/{len(r.pours)} within ±{tol}, mean |error| "
            f"{r.mean_abs_error:.1f}")
