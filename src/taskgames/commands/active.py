"""``active-learn``: the robot asks for the demonstrations it needs (issue 16)."""

from __future__ import annotations

import reprlib

import typer

from taskgames.commands._options import StoreOption, check_range, comma_list, fail


def _ints(option: str, text: str, example: str) -> tuple[int, ...]:
    try:
        return tuple(int(t) for t in comma_list(text))
    except ValueError:
        fail(f"{option} takes whole numbers separated by commas, e.g. {example}; got {text!r}")


def active_learn_cmd(
    store: StoreOption = "episodes",
    out: str = typer.Option("experiments-out/active-learning", "--out",
                            help="Folder for the strategies' stores, table.json/.md, the plot."),
    rounds: int = typer.Option(4, "--rounds", help="Rounds of propose, collect, learn, "
                                                   "evaluate."),
    budget: int = typer.Option(16, "--budget", help="New episodes per strategy and seed, over "
                                                    "all rounds."),
    seeds: str = typer.Option("0,1,2", "--seeds", help="Seeds, comma-separated (one run of "
                                                       "each strategy per seed)."),
    targets: str = typer.Option("10,15,20,25,30", "--targets",
                                help="Targets of the condition space (particles)."),
    strategies: str = typer.Option("active,uniform", "--strategies",
                                   help="active (the weakest situations) and/or uniform."),
    workers: int = typer.Option(None, "--workers", help="Processes (default: CPU count)."),
    uniform_every_round: bool = typer.Option(
        True, "--uniform-every-round/--uniform-final-only",
        help="Evaluate the baseline after every round, or after its last only (less CPU)."),
    model_seed: int = typer.Option(None, "--model-seed",
                                   help="One seed for every fit and evaluation pour (the runs "
                                        "then differ only in what they collect); default: "
                                        "each run's seed."),
    per_situation: int = typer.Option(2, "--per-situation",
                                      help="Demonstrations the robot asks for per weak "
                                           "situation."),
    new_weight: int = typer.Option(2, "--new-weight",
                                   help="Times each new demonstration (either strategy) "
                                        "enters the fit."),
    features: str = typer.Option("togo,flow,empty", "--features",
                                 help="ρ columns of every fit (docs/pour_amount_robot.md §2 "
                                      "and §6; the robot experiment's are poured,rate,empty)."),
    n_average: int = typer.Option(5, "--n-average",
                                  help="ExtGMM fits (EM seeds) whose regressions the robot "
                                       "averages (5: the most accurate measured; 1: one fit)."),
):
    """Rounds of propose -> collect -> learn -> evaluate, against a uniform baseline."""
    from pathlib import Path

    check_range("--rounds", rounds, 1, 50)
    check_range("--budget", budget, 1, 10_000, "episodes")
    check_range("--workers", workers, 1)
    check_range("--per-situation", per_situation, 1, 100)
    check_range("--new-weight", new_weight, 1, 100)
    check_range("--n-average", n_average, 1, 20)
    if budget < rounds:
        fail(f"--budget {budget} is less than one episode a round for --rounds {rounds}; "
             "raise --budget or lower --rounds")
    sd = _ints("--seeds", seeds, "0,1,2")
    tg = _ints("--targets", targets, "10,15,20,25,30")
    st = tuple(comma_list(strategies))
    from taskgames.experiments.game_features import check_features

    try:
        fs = check_features(comma_list(features))
    except ValueError as exc:
        fail(f"--features {reprlib.repr(features)}: {exc}")  # a stranger's value, shortened
    if not Path(store).is_dir():
        fail(f"no episode store at {store!r}; record pour-amount demonstrations with "
             f"`taskgames collect --game pour-amount --store {store}`")
    from taskgames.experiments.active.loop import run_active_learning
    from taskgames.experiments.active.result import summary_text, write_outputs

    try:
        res = run_active_learning(store, out=out, rounds=rounds, budget=budget, seeds=sd,
                                  targets=tg, strategies=st, workers=workers,
                                  uniform_every_round=uniform_every_round,
                                  model_seed=model_seed, per_situation=per_situation,
                                  new_weight=new_weight, n_average=n_average, features=fs)
    except ValueError as exc:
        fail(exc)
    paths = write_outputs(res, out)
    typer.echo(summary_text(res))
    typer.echo(f"table: {paths['md']}; plot: {paths['plot']}")


def register(app: typer.Typer) -> None:
    """Add this group's commands to ``app``."""
    app.command("active-learn")(active_learn_cmd)
