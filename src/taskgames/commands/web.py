"""The browser game: ``taskgames play``."""

from __future__ import annotations

from pathlib import Path

import typer

from taskgames.commands._options import GameName, StoreOption, check_range, fail, need_extra


def play_cmd(
    game: GameName = typer.Option(None, "--game", help="The game to serve (default "
                                  "pour-no-spill), as a one-game study with defaults."),
    study: Path = typer.Option(None, "--study", help="A study file (TOML, see "
                               "examples/study.toml): games, conditions, consent, completion."),
    port: int = typer.Option(8000, "--port", help="TCP port to listen on (0: any free one)."),
    store: StoreOption = "episodes",
    host: str = typer.Option("127.0.0.1", "--host", help="Address to listen on."),
    trials: int = typer.Option(None, "--trials", help="Trials per player (default: full session;"
                               " with --study the study file says)."),
    fps: float = typer.Option(30.0, "--fps", help="Pose frames streamed per second (30..120)."),
    max_players: int = typer.Option(8, "--max-players", help="Players served at once."),
    max_waiting: int = typer.Option(64, "--max-waiting", help="Arrivals beyond --max-players "
                                    "that wait in line (shown their place); more are refused."),
    seed: int = typer.Option(None, "--seed", help="Seed of the session seeds (default: random)."),
    workers: int = typer.Option(None, "--workers", help="Worker processes the trials play in "
                                "(default: one per core; 0: in the server process). With --ray:"
                                " Ray actors (default: one per CPU of the cluster)."),
    ray: str = typer.Option(None, "--ray", help="Play the trials in Ray actors on this cluster: "
                            "auto (the one `ray start` runs here), HOST:PORT of its head, or "
                            "local (a private instance). The store must be on storage all "
                            "nodes share."),
    public_host: list[str] = typer.Option(
        None, "--public-host", help="A name players use to reach this server, besides localhost "
        "(repeatable); other Host names are refused (DNS rebinding)."),
):
    """Serve the pouring game (or a study) in the browser; every trial is recorded into the
    store. The admin page /admin needs the token from the environment variable the study file
    names (default TASKGAMES_ADMIN_TOKEN).
    """
    need_extra("play", "web", "fastapi", "uvicorn", "websockets")
    from taskgames.record.errors import EpisodeError
    from taskgames.record.plan import PlanError
    from taskgames.record.study import Study, StudyError, load_study
    from taskgames.web.server import serve

    check_range("--port", port, 0, 65535)
    check_range("--trials", trials, 1)
    check_range("--max-players", max_players, 1)
    check_range("--max-waiting", max_waiting, 0)
    check_range("--workers", workers, 0)
    if ray is not None:
        need_extra("play --ray", "cluster", "ray")
    elif workers is None:
        import os

        workers = os.cpu_count() or 1
    the_study = None
    if study is not None:
        if game is not None or trials is not None:
            fail(f"--{'game' if game is not None else 'trials'} cannot be combined with "
                 "--study: the study file names its games and trials")
        try:
            the_study = load_study(study)
            token = the_study.admin.resolve_token(study.parent)
        except StudyError as exc:
            fail(exc)
        game = the_study.games[0].game
        what = f"study {the_study.id!r} ({study})"
    else:
        game = game or "pour-no-spill"
        try:
            token = Study.one_game(game, 1).admin.resolve_token()
        except StudyError:
            token = None  # the --game form runs without the admin page unless the token is set
        what = game

    def ready(url: str) -> None:
        typer.echo(f"taskgames play: {what} at {url}  (episodes go to {store}; Ctrl-C stops)")
        typer.echo(f"  admin page: {url}admin" if token else
                   "  admin page: off (export TASKGAMES_ADMIN_TOKEN to switch it on)")

    try:
        serve(host=host, port=port, game=game, store=store, n_trials=trials, fps=fps,
              max_players=max_players, max_waiting=max_waiting, seed=seed,
              workers=workers or 0, ray=ray,
              public_hosts=tuple(public_host or ()),
              study=the_study, admin_token=token, on_ready=ready, log_level="warning")
    except (ValueError, RuntimeError, EpisodeError, PlanError) as exc:
        fail(exc)


def register(app: typer.Typer) -> None:
    """Add this group's commands to ``app``."""
    app.command("play")(play_cmd)
