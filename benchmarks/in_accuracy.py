"""How far the ends of the ``in(P, Region)`` intervals are from the truth (docs/timelines.md).

Each trial is recorded twice: with the kitchen's tolerances (what ``collect`` stores) and with
every tolerance 0 (every state at every 1 ms step: the ground truth, since the monitors never
change the simulation). The stored episode's timeline (default ``TimelineConfig``,
``in_resolution`` 5 ms) is compared with the every-step one computed at every step
(``in_resolution`` 0), interval by interval; ``--only`` isolates one cause.

    .venv/bin/python benchmarks/in_accuracy.py --game pour-no-spill --seeds 0 1 2 3
"""

from __future__ import annotations

import argparse

import numpy as np

from taskgames.games import get_game
from taskgames.record.collect import KITCHEN_TOLERANCES
from taskgames.record.runner import record_trial
from taskgames.timeline import TimelineConfig, build_timeline


def _timeline(ep, in_resolution: float):
    return build_timeline(meta=ep.meta, world=ep.world, contacts=ep.contacts, inputs=ep.inputs,
                          config=TimelineConfig(in_resolution=in_resolution))


def in_end_errors(game: str, seed: int, only: str = "") -> np.ndarray:
    """Largest begin/end error (s) of every particle's ``in`` interval, one trial.

    ``only="resolution"``: every-step data tested every 5 ms (the grid alone);
    ``only="logging"``: stored data tested at every logged time (on-change logging alone).
    Raises AssertionError when a fluent has another number of intervals than the truth."""
    g = get_game(game)
    trial = g.trials(seed=seed, n_trials=1)[0]
    truth_ep = record_trial(g, trial, session_seed=seed,
                            tolerances={k: 0.0 for k in KITCHEN_TOLERANCES})
    stored_ep = (truth_ep if only == "resolution" else
                 record_trial(g, trial, session_seed=seed, tolerances=KITCHEN_TOLERANCES))
    truth = _timeline(truth_ep, 0.0)
    got = _timeline(stored_ep, 0.0 if only == "logging" else TimelineConfig().in_resolution)
    errs = []
    for key, iv in truth.fluents.items():
        if key[0] != "in" or not key[1].startswith("particle"):
            continue
        mine = got.fluents.get(key)
        assert mine is not None and len(mine) == len(iv), (key, iv, mine)
        errs += [max(abs(a.begin - b.begin), abs(a.end - b.end))
                 for a, b in zip(iv, mine, strict=True)]
    return np.array(errs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--game", default="pour-no-spill")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--only", choices=["", "resolution", "logging"], default="")
    args = ap.parse_args()
    for seed in args.seeds:
        d = in_end_errors(args.game, seed, args.only) * 1e3
        print(f"{args.game} seed {seed}: {d.size} in() intervals, error max {d.max():.1f} ms, "
              f"99th percentile {np.percentile(d, 99):.1f} ms, median {np.median(d):.1f} ms")


if __name__ == "__main__":
    main()
