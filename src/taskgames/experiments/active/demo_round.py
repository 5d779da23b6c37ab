"""The short version for ``make demo``: one active round after the robot experiment.

The robot has just poured at the targets the demo asked for (:func:`run_pour_amount_robot`); it
scores every situation of the condition space with those measured errors and the novelty of
the others (:mod:`.scoring`), queues the ``k`` weakest in the plan of a store of their own
(``out/active/episodes``: the demo's report describes the demo's games, so their store is left
as it is; source ``active-learning``), the simulated player plays them, the robot relearns from all
demonstrations and pours the asked situations again. The full experiment with the baseline is
``taskgames active-learn`` (:mod:`.loop`).
"""

from __future__ import annotations

import html
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from taskgames.experiments.active.collecting import DemoCache, collect_conditions
from taskgames.experiments.active.loop import NEW_WEIGHT, PER_SITUATION, SOURCES, Pour, evaluate
from taskgames.experiments.active.proposals import (
    Rejected,
    condition_space,
    keys_of,
    pick_active,
)
from taskgames.experiments.active.scoring import TOL, SituationScore, score_situations
from taskgames.experiments.game_demos import N_COMPONENTS, fit_game_models


@dataclass
class DemoRound:
    """What the round asked for and how the robot poured there before and after."""

    scores: list[SituationScore]
    asked: list[dict]
    rejected: list[Rejected]
    episodes: list[str]
    before: dict = field(default_factory=dict)
    """Situation key -> signed error of the pour before the round."""
    after: list[Pour] = field(default_factory=list)

    def rows(self) -> list[dict]:
        """One row per asked situation.

        Its score, novelty, how it was scored and the error before and after.
        """
        by = {s.key: s for s in self.scores}
        rows = []
        for p in self.after:
            s = by[p.key]
            rows.append({"container": p.key[0], "fill level": p.key[1], "target": p.key[2],
                         "score": round(s.score, 2), "novelty (nats)": round(s.novelty, 1),
                         "scored by": "measured error" if s.tried else "novelty",
                         "error before": self.before.get(p.key), "error after": p.error})
        return rows

    def report_section(self) -> tuple[str, str]:
        """The report's section.

        ``(title, HTML)`` with what was asked, what was played and the table.
        """
        from taskgames.analysis.report import table_html

        rows = self.rows()
        before = [abs(v) <= TOL for v in self.before.values() if v is not None]
        after = [abs(p.error) <= TOL for p in self.after]
        text = (f"One active round of the demo: the robot scored {len(self.scores)} situations "
                f"(targets × containers × fill levels; {len(self.rejected)} combinations the "
                "game cannot play were rejected, e.g. "
                f"{html.escape(self.rejected[0].reason) if self.rejected else '–'}), asked for "
                f"{len(self.asked)} demonstrations of the weakest (queued in the store's plan, "
                f"played by the simulated player: {len(self.episodes)} episodes), relearned and "
                f"poured there again: {sum(before)}/{len(before)} within ±{TOL} before, "
                f"{sum(after)}/{len(after)} after. <code>taskgames active-learn</code> runs "
                "whole rounds against a uniform baseline (docs/pour_amount_robot.md §6).")
        return ("The robot asks for demonstrations (one active round)",
                f"<p>{text}</p>\n" + table_html(rows))


def run_demo_round(store, robot, *, k: int = 4, seed: int = 0, workers: int | None = None,
                   n_components: int = N_COMPONENTS, fresh: bool = False,
                   per_situation: int = PER_SITUATION, new_weight: int = NEW_WEIGHT,
                   console=None) -> DemoRound:
    """One round after ``robot`` (a :class:`PourAmountResult`).

    Parameters
    ----------
    store : path
        Store for the round's plan and episodes (made if missing; with ``fresh`` a previous
        one is removed first); the robot relearns from ``robot.models.demos`` and these.
    robot : PourAmountResult
    k : int
        Demonstrations to ask for, ``per_situation`` of each weak situation; each enters the
        fit ``new_weight`` times (as in :func:`.loop.run_active_learning`).
    """
    import shutil
    from pathlib import Path

    from rich.console import Console

    console = console or Console()
    if fresh and Path(store).exists():
        shutil.rmtree(store)
    models = robot.models
    # Only containers the robot has demonstrations of can be poured and scored.
    space, rejected = condition_space(containers=tuple(models.ext))
    keys = keys_of(space)
    measured: dict = {}
    for o in robot.outcomes:
        key = (o.container, o.fill_level, o.target)
        if o.model == "ExtGMM" and key in keys:
            measured.setdefault(key, []).append(float(o.poured - o.target))
    scores = score_situations(models, keys, measured)
    asked = pick_active(scores, k, rng=np.random.default_rng(seed), per_situation=per_situation)
    for c in asked:
        console.print(f"asking for a demonstration: {c}")
    cache = DemoCache()
    cache.demos.update({d.episode_id: d for d in models.demos})
    todo = keys_of(asked)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        eids = collect_conditions(store, asked, source=SOURCES["active"], seed=seed,
                                  pool=pool)
        demos = cache.update(store)
        before = {key: v[0] for key, v in measured.items() if key in todo}
        untried = [key for key in todo if key not in before]
        for p in evaluate(models, untried, seed=seed, pool=pool):
            before[p.key] = float(p.error)
        old = {d.episode_id for d in models.demos}
        fresh_demos = [d for d in demos if d.episode_id not in old]
        new = fit_game_models(list(models.demos) + fresh_demos * new_weight,
                              n_components=n_components, features=models.features, seed=seed)
        after = evaluate(new, todo, seed=seed, pool=pool)
    res = DemoRound(scores=scores, asked=asked, rejected=rejected, episodes=eids,
                    before={key: int(v) for key, v in before.items()}, after=after)
    rows = res.rows()
    if rows:
        from rich.table import Table

        table = Table(title="the situations asked for: error before and after relearning")
        for col in rows[0]:
            table.add_column(col, justify="left" if col in ("container", "scored by")
                             else "right")
        for r in rows:
            table.add_row(*(f"{v:.3g}" if isinstance(v, float) else str(v)
                            for v in r.values()))
        console.print(table)
    return res
