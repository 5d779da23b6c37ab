"""The main job and the robot experiments.

``demo``; ``experiment pouring|drinking|handover|pour-amount-robot``.
"""

from __future__ import annotations

import typer

from taskgames.commands._options import PlayerName, check_range, comma_list, fail


def demo_cmd(
    full: bool = typer.Option(False, "--full", help="The paper's 80 trials per game."),
    out: str = typer.Option("out", "--out", help="Folder for the store, plots and report."),
    player: PlayerName = typer.Option("scripted", "--player", help="Simulated player."),
    seed: int = typer.Option(0, "--seed", help="Session seed (trial order, noise)."),
    workers: int = typer.Option(None, "--workers", help="Processes (default: CPU count)."),
    robot: bool = typer.Option(True, "--robot/--no-robot", help="Run the robot experiment."),
):
    """The main job end to end: games, episodes, timelines, queries, learning, robot, report."""
    from pathlib import Path

    from taskgames.experiments.demo import DemoConfig, run_demo

    check_range("--workers", workers, 1)
    kw = dict(out=Path(out), player=player, seed=seed, workers=workers, robot=robot)
    cfg = DemoConfig.full(**kw) if full else DemoConfig(**kw)
    run_demo(cfg)
experiment_app = typer.Typer(help="The action-model paper's robot experiments (simulated iiwa).",
                             no_args_is_help=True)


def _experiment_out(out: str | None, name: str):
    from pathlib import Path

    return Path(out) if out else Path("experiments-out") / name


@experiment_app.command("pouring")
def experiment_pouring(
    seed: int = typer.Option(0, help="Seed of every random choice."),
    out: str = typer.Option(None, help="Folder for the plot (default experiments-out/pouring)."),
):
    """Table I / Fig. 3: final liquid heights from 0 %, 10 %, 40 % for ExtGMM and GeoGMM."""
    from taskgames.experiments import pouring

    res = pouring.run(seed=seed, out=_experiment_out(out, "pouring"))
    typer.echo(f"plot: {res['plot']}")


@experiment_app.command("drinking")
def experiment_drinking(
    seed: int = typer.Option(0, help="Seed of every random choice."),
    out: str = typer.Option(None, help="Folder for the plot (default experiments-out/drinking)."),
):
    """Fig. 2: tilt and rim force over time with a moving head, ExtGMM vs GeoGMM."""
    from taskgames.experiments import drinking

    res = drinking.run(seed=seed, out=_experiment_out(out, "drinking"))
    typer.echo(f"plot: {res['plot']}")


@experiment_app.command("handover")
def experiment_handover(
    seed: int = typer.Option(0, help="Seed of every random choice."),
    out: str = typer.Option(None, help="Folder for the plot (default experiments-out/handover)."),
    runs: int = typer.Option(25, help="Runs per approach (1..400; the 40 settings of 5 objects x "
                              "2 starts x 4 hands repeat beyond 40)."),
):
    """Table II: 25 handovers per approach (GeoGMM, ThGMM, ExtGMM) with pushes and a person."""
    from taskgames.experiments import handover

    check_range("--runs", runs, 1, 400)
    res = handover.run(seed=seed, out=_experiment_out(out, "handover"), n_runs=runs)
    typer.echo(f"plot: {res['plot']}")
@experiment_app.command("pour-amount-robot")
def pour_amount_robot_cmd(
    store: str = typer.Option("episodes", "--store", help="Episode store with pour-amount games."),
    out: str = typer.Option("experiments-out/pour-amount-robot", "--out",
                            help="Folder for models, table.json and the plot."),
    targets: str = typer.Option("20,10,30", "--targets", help="Amounts, comma-separated."),
    features: str = typer.Option("poured,rate,empty", "--features",
                                 help="ρ columns (see docs/pour_amount_robot.md)."),
    workers: int = typer.Option(None, "--workers", help="Processes (default: CPU count)."),
):
    """The arm pours with ExtGMM and GeoGMM learned from the games, for every fill level."""
    check_range("--workers", workers, 1)
    from taskgames.experiments.pour_amount_robot import run_pour_amount_robot

    try:
        try:
            tg = tuple(int(t) for t in comma_list(targets))
        except ValueError as exc:
            raise ValueError(f"--targets must be whole particle counts separated by commas, "
                             f"e.g. 20,10,30; got {targets!r}") from exc
        run_pour_amount_robot(store, out=out, targets=tg, workers=workers,
                              features=comma_list(features))
    except ValueError as exc:
        fail(exc)


def register(app: typer.Typer) -> None:
    """Add this group's commands to ``app``."""
    app.command("demo")(demo_cmd)
    app.add_typer(experiment_app, name="experiment")
