"""Collect a session of trials with a simulated player into an episode store, in parallel."""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

from taskgames.games import get_game
from taskgames.record.runner import record_trial

log = logging.getLogger(__name__)

KITCHEN_TOLERANCES = {"pos": 1.5e-3, "quat": 1e-2, "lin_vel": 0.25, "ang_vel": 5.0,
                      "bbox": 1.5e-3, "force": 0.5, "torque": 0.05, "normal": 0.1}
"""Change thresholds of the monitors for kitchen episodes (SI units: m, quaternion component,
m/s, rad/s, N, N m). Chosen with ``benchmarks/sim_speed.py`` so the files are about 10× smaller
than a dump of every state at every step; 1.5 mm and 0.6° are far finer than any fluent
threshold in ``timeline`` (a particle is 5 mm in radius). A 5 mm particle spinning at 5 rad/s
moves its surface by 25 mm/s: angular velocity is the least informative state of the mix."""


def _play_one(game_name: str, game_kwargs: dict, trial, player: str, seed: int,
              store_path: str, on_added: Callable[[Path], object] | None = None) -> dict:
    from taskgames.record.store import EpisodeStore

    game = get_game(game_name, **game_kwargs)
    ep = record_trial(game, trial, player=player, session_seed=seed,
                      tolerances=KITCHEN_TOLERANCES)
    # on_added runs here, in the worker, so indexing goes in parallel with the other trials.
    store = EpisodeStore.open(store_path, on_added=on_added)
    eid = store.add(ep.meta, ep.world, ep.contacts, ep.inputs)
    return {"episode_id": eid, "trial": trial.index, "condition": ep.meta["condition"],
            "score": ep.meta["score"], "status": ep.meta["status"]}


def collect(
    game: str,
    *,
    store: str | Path,
    trials: int | None = None,
    player: str = "scripted",
    seed: int = 0,
    workers: int | None = None,
    game_kwargs: dict | None = None,
    progress: bool = True,
    on_added: Callable[[Path], object] | None = None,
) -> list[dict]:
    """Play ``trials`` trials of ``game`` and add them to the store at ``store``.

    The store is created when the folder does not exist. Trials run in ``workers`` processes
    (default: the CPU count); each trial is seeded from ``(seed, trial index)`` so the result
    does not depend on the number of workers. ``on_added`` is called with each episode's
    folder in the worker right after it is stored (see ``EpisodeStore``; a picklable function,
    e.g. ``taskgames.timeline.index.index_episode``). Returns one summary dict per trial, by
    trial.
    """
    from taskgames.record.store import EpisodeStore

    g = get_game(game, **(game_kwargs or {}))
    plan = g.trials(seed=seed, n_trials=trials)
    path = Path(store)
    if not path.exists():
        EpisodeStore.create(path)
    else:
        EpisodeStore.open(path)  # fails early, with the fix, when it is not a store
    workers = workers or os.cpu_count() or 1
    out: list[dict] = []
    columns = ("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn())
    with Progress(*columns, disable=not progress) as bar:
        task = bar.add_task(f"{game} ({player})", total=len(plan))
        if workers == 1:
            for t in plan:
                out.append(_play_one(game, game_kwargs or {}, t, player, seed, str(path),
                                     on_added))
                bar.advance(task)
        else:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                futs = [pool.submit(_play_one, game, game_kwargs or {}, t, player, seed,
                                    str(path), on_added) for t in plan]
                for f in as_completed(futs):
                    out.append(f.result())
                    bar.advance(task)
    out.sort(key=lambda r: r["trial"])
    return out


def score_table(title: str, rows: list[dict]):
    """A rich Table of the per-trial summaries that :func:`collect` returns."""
    from rich.table import Table

    table = Table(title=title)
    for col in ("trial", "condition", "on maker", "spilled", "in container", "points"):
        table.add_column(col)
    for r in rows:
        s, c = r["score"], r["condition"]
        cond = ", ".join(f"{k}={v}" for k, v in c.items() if v is not None)
        table.add_row(str(r["trial"]), cond, str(s["on_maker"]), str(s["spilled"]),
                      str(s["in_container"]), str(s["points"]))
    return table
