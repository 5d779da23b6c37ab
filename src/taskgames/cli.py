"""The `taskgames` command line: one sub-command per job.

Each job's implementation lives in its layer; this module only parses arguments and wires them.
"""

from __future__ import annotations

import logging
import os

import typer

from taskgames.commands._display import answer_table, id_column, plural, show, stats_tables
from taskgames.commands._options import (
    CommandGroup,
    GameName,
    ModelName,
    PlayerName,
    check_out_file,
    check_range,
    comma_list,
    fail,
    query_filters,
    where_option,
)

# Offscreen rendering must be chosen before MuJoCo is first imported.
os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

app = typer.Typer(
    cls=CommandGroup,
    name="taskgames",
    help="Games with a purpose for robot task models: collect, query, analyse, learn, execute.",
    no_args_is_help=True,
    add_completion=False,
)


@app.callback()
def _main(verbose: bool = typer.Option(False, "--verbose", "-v", help="Log debug messages.")):
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
    )
    # PyOpenGL announces at INFO that an optional accelerator is missing; nobody needs that.
    logging.getLogger("OpenGL").setLevel(logging.WARNING)


# --- commands are added below, one block per job ------------------------------------------------


# --- analysis: the HTML report (issue 4) ---------------------------------------------------------
@app.command("report")
def report_cmd(
    store: str = typer.Option("episodes", "--store", help="Episode store folder."),
    out: str = typer.Option("report.html", "--out", help="HTML file to write."),
    seed: int = typer.Option(0, "--seed", help="Seed of the trajectory clustering."),
    section: list[str] = typer.Option(
        [], "--section", help="Extra section TITLE=FILE.html (repeatable), appended verbatim."
    ),
    strict: bool = typer.Option(False, "--strict",
                                help="Exit with status 1 when a damaged episode was skipped."),
):
    """Analyse the store and write one self-contained HTML report (figures 5-10, findings).

    Damaged episodes are left out, named on stderr and in the report."""
    from pathlib import Path

    from taskgames.analysis.pipeline import report_from_store
    from taskgames.record.errors import EpisodeError
    from taskgames.record.scan import describe_skipped

    check_out_file("--out", out)
    extra = []
    for s in section:
        title, sep, path = s.partition("=")
        if not sep or not Path(path).is_file():
            fail(f"--section must be TITLE=FILE.html with an existing file, got {s!r}")
        extra.append((title, Path(path).read_text(encoding="utf-8")))
    skipped: list = []
    try:
        path = report_from_store(store, out, seed=seed, extra_sections=extra, skipped=skipped)
    except (ValueError, RuntimeError, EpisodeError) as exc:
        fail(exc)
    if skipped:
        typer.echo(describe_skipped(skipped), err=True)
    typer.echo(str(Path(path).resolve()))
    if strict and skipped:
        raise typer.Exit(1)


# --- simulator: collect, render, demo (issue 2) -------------------------------------------------
@app.command("collect")
def collect_cmd(
    game: GameName = typer.Option(..., "--game", help="The game to play."),
    player: PlayerName = typer.Option("scripted", "--player", help="Simulated player (noisy: "
                                      "three times the hand noise, faster tilting)."),
    trials: int = typer.Option(None, "--trials", help="Number of trials (default: full session)."),
    store: str = typer.Option("episodes", "--store", help="Episode store folder."),
    seed: int = typer.Option(0, "--seed", help="Session seed (trial order, noise)."),
    workers: int = typer.Option(None, "--workers", help="Processes (default: CPU count)."),
    resume: bool = typer.Option(True, "--resume/--no-resume",
                                help="Skip the trials already in the store (default); "
                                     "--no-resume refuses to run if any is."),
    ray: str = typer.Option(None, "--ray", metavar="ADDRESS",
                            help="Play the trials as Ray tasks on the cluster at ADDRESS (auto: "
                                 "the one `ray start` runs here; host:port; local: a private "
                                 "instance); the store must be on storage all nodes share. "
                                 "Needs the ray extra."),
):
    """Play trials of a game with a simulated player and record them into a store.

    Re-running with the same --seed resumes: trials already stored are not played again."""
    from rich.console import Console

    from taskgames.record.collect import collect, collect_summary, score_table
    from taskgames.record.errors import EpisodeError
    from taskgames.timeline.index import index_episode

    check_range("--trials", trials, 1)
    check_range("--workers", workers, 1)
    try:
        # Each worker indexes its episode's timeline right after storing it.
        rows = collect(game, store=store, trials=trials, player=player, seed=seed,
                       workers=workers, on_added=index_episode, resume=resume, ray=ray)
    except (ValueError, EpisodeError) as exc:
        fail(exc)
    except (RuntimeError, OSError) as exc:  # --ray: no cluster, store not shared
        if ray is None:
            raise
        fail(exc)
    Console().print(score_table(f"{game}: {len(rows)} trials in {store}", rows))
    typer.echo(collect_summary(rows))


@app.command("render")
def render_cmd(
    episode: str = typer.Argument(..., help="Episode id (with --store) or episode directory."),
    out: str = typer.Option("clip.gif", "--out", help="GIF to write."),
    store: str = typer.Option("episodes", "--store", help="Episode store folder."),
    fps: int = typer.Option(20, "--fps", help="Frames per second of episode time (1..100)."),
):
    """Render an episode offscreen to a GIF."""
    from pathlib import Path

    from taskgames.record import EpisodeError, read_episode
    from taskgames.record.render import render_episode

    check_range("--fps", fps, 1, 100, "frames per second")
    path = Path(episode)
    if not (path / "meta.json").exists():
        path = Path(store) / episode
    try:
        ep = read_episode(path)
    except EpisodeError as exc:
        fail(exc)
    typer.echo(render_episode(ep, out, fps=fps))


# --- timelines and knowledge base: query, stats (docs/timelines.md) -----------------------------
@app.command("query")
def query_cmd(
    goal: str = typer.Argument(..., help='A Prolog goal, e.g. "holds_tt(held(hand, mug), I, TL)".'),
    store: str = typer.Option("episodes", "--store", help="Episode store folder."),
    where: list[str] = typer.Option([], "--where", help="Filter episodes: key=value (repeat)."),
    rules: list[str] = typer.Option([], "--rules", help="Rule file (.pl clauses) to load."),
    as_json: bool = typer.Option(False, "--json", help="Print the answers as JSON."),
    timeout: float = typer.Option(5.0, "--timeout", help="Time limit of the query (s)."),
    all_proofs: bool = typer.Option(False, "--all", help="Keep repeated answers (one per proof)."),
    limit: int = typer.Option(100_000, "--limit", help="Stop after this many answers."),
    strict: bool = typer.Option(False, "--strict",
                                help="Exit with status 1 when a damaged episode was skipped."),
):
    """Run a Prolog query over the episodes' timelines; print a table of bindings.

    The query is untrusted: allowlisted, run in a locked-down worker process. Answers are shown
    in time order per timeline; --json keeps the engine's order and every digit. Damaged
    episodes are skipped and named."""
    import json as _json

    from taskgames.kb import KnowledgeBase, QueryError
    from taskgames.kb.errors import check_goal, check_limit, check_timeout
    from taskgames.record.errors import EpisodeError
    from taskgames.record.scan import describe_skipped

    def refuse(exc: QueryError) -> None:
        fail(exc, kind=exc.kind)

    try:  # bad parameters are refused before the store is read
        check_goal(goal), check_timeout(timeout), check_limit(limit)
        filters = query_filters(where, rules)
    except QueryError as exc:
        refuse(exc)
    try:
        # One query per process: value rows as text beat reading every index to fill them.
        kb = KnowledgeBase.from_store(store, where=filters, rules=rules,
                                      rows_by_reference=False)
    except QueryError as exc:
        refuse(exc)
    except (ValueError, EpisodeError) as exc:
        refuse(QueryError("store", str(exc)))
    if kb.skipped:
        typer.echo(describe_skipped(kb.skipped), err=True)
    try:
        answers = kb.query(goal, timeout=timeout, limit=limit, distinct=not all_proofs)
    except QueryError as exc:
        refuse(exc)
    if as_json:
        typer.echo(_json.dumps({"answers": answers, "truncated": kb.truncated}))
    elif not answers:
        typer.echo("false (no answers)")
    elif not answers[0]:
        typer.echo(f"true ({plural(len(answers), 'answer')})")
    else:
        show(answer_table(answers, len(kb), kb.truncated))
    if strict and kb.skipped:
        raise typer.Exit(1)


@app.command("index")
def index_cmd(
    store: str = typer.Option("episodes", "--store", help="Episode store folder."),
    where: list[str] = typer.Option([], "--where", help="Filter episodes: key=value (repeat)."),
    force: bool = typer.Option(False, "--force", help="Rebuild every index, even fresh ones."),
):
    """Compute each episode's timeline once and save it beside the episode (timeline index).

    Fresh indexes are reused; missing, damaged or stale ones (other thresholds or timeline code
    version) are rebuilt. `collect` indexes new episodes as it stores them.
    """
    from taskgames.record.errors import EpisodeError
    from taskgames.timeline.index import index_store_report

    try:
        rep = index_store_report(store, where=where_option(where), force=force)
    except (ValueError, EpisodeError) as exc:
        fail(exc)
    typer.echo(f"{len(rep.built)} indexed, {len(rep.reused)} reused, {len(rep.skipped)} "
               f"skipped (damaged), {rep.filtered} not matching in {rep.seconds:.1f} s")
    if rep.indexes:
        import time

        from taskgames.kb import KnowledgeBase, QueryError

        # The facts cache of this selection, compiled now, so the first query loads it fast.
        t0 = time.perf_counter()
        try:
            KnowledgeBase.from_store(store, where=where_option(where), progress=False).close()
            typer.echo(f"facts cache of {len(rep.indexes)} timelines ready in "
                       f"{time.perf_counter() - t0:.1f} s")
        except (QueryError, OSError) as exc:  # the indexes are saved; the first query retries
            typer.echo(f"facts cache not built ({exc}); the first query builds it", err=True)
    for name, why in rep.skipped:
        typer.echo(f"skipped {name}: {why}")
    for name, why in rep.unsaved:
        typer.echo(f"not saved {name}: {why}")


@app.command("stats")
def stats_cmd(
    store: str = typer.Option("episodes", "--store", help="Episode store folder."),
    where: list[str] = typer.Option([], "--where", help="Filter episodes: key=value (repeat)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object per episode."),
    strict: bool = typer.Option(False, "--strict",
                                help="Exit with status 1 when a damaged episode was skipped."),
):
    """The paper's questions per episode: spilled, on the maker, pancake, pour height/angle.

    One table per game (units in the headers; docs/timelines.md defines each column). Damaged
    episodes are skipped and named on stderr."""
    import json as _json

    import pyarrow as pa

    from taskgames.record.errors import EpisodeError
    from taskgames.record.scan import describe_skipped
    from taskgames.timeline.stats import STATS_SCHEMA, episode_stats
    from taskgames.timeline.store import iter_store

    skipped: list = []
    try:
        # stats_table(store, where=...), keeping what was skipped
        episodes = iter_store(store, where_option(where), skipped=skipped)
        table = pa.Table.from_pylist([episode_stats(ep) for ep in episodes], schema=STATS_SCHEMA)
    except (ValueError, EpisodeError) as exc:
        fail(exc)
    if skipped:
        typer.echo(describe_skipped(skipped), err=True)
    rows = table.to_pylist()
    if as_json:
        typer.echo(_json.dumps(rows))
    elif not rows:
        typer.echo(f"no episodes in {store}" + (f" ({len(skipped)} damaged skipped)"
                                                 if skipped else ""))
    for heading, t in [] if as_json else stats_tables(rows, store + (
            f" ({len(skipped)} damaged skipped)" if skipped else "")):
        typer.echo(heading)
        show(t)
    if strict and skipped:
        raise typer.Exit(1)


# --- issue 2 (record): taskgames episodes list|show|delete, taskgames sql ---------------------
episodes_app = typer.Typer(help="List, show and delete the episodes of a store.",
                           no_args_is_help=True)
app.add_typer(episodes_app, name="episodes")


def _episodes_fail(exc: Exception) -> None:
    fail(exc.args[0] if isinstance(exc, KeyError) and exc.args else exc)


@episodes_app.command("list")
def episodes_list_cmd(
    store: str = typer.Option("episodes", "--store", help="Episode store folder."),
    where: list[str] = typer.Option([], "--where", help="Filter: key=value (meta or condition "
                                    "key, e.g. game=pour-no-spill, viscosity=3); repeat."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON lines of meta (no XML)."),
    status: str = typer.Option("complete", "--status", help="complete, abandoned, failed or "
                               "all (what stats, query, report and SQL's `episodes` read: "
                               "complete)."),
):
    """List the complete episodes of a store (--status all: every one).

    Damaged ones are skipped and named on stderr."""
    import json

    from rich.table import Table

    from taskgames.record.errors import EpisodeError
    from taskgames.record.scan import check_status, describe_skipped
    from taskgames.record.store import EpisodeStore

    skipped: list = []
    try:
        filters = where_option(where)
        if check_status(status) is not None:
            filters.setdefault("status", status)
        metas = EpisodeStore.open(store).list(skipped=skipped, **filters)
    except (EpisodeError, ValueError) as exc:
        _episodes_fail(exc)
    if skipped:
        typer.echo(describe_skipped(skipped), err=True)
    if as_json:
        for m in metas:
            typer.echo(json.dumps({k: v for k, v in m.items() if k != "model_xml"}))
        return
    what = "" if status == "all" else f"{status} "
    table = Table(title=f"{plural(len(metas), what + 'episode')} in {store}")
    id_column(table, "id", [m["episode_id"] for m in metas])
    for col in ("game", "trial", "player", "status", "condition", "score", "seconds"):
        table.add_column(col, justify="right" if col in ("trial", "seconds") else "left",
                         overflow="fold")
    for m in metas:
        table.add_row(m["episode_id"], m["game"], str(m["trial"]), m["player"], m["status"],
                      " ".join(f"{k}={v}" for k, v in m["condition"].items() if v is not None),
                      " ".join(f"{k}={v}" for k, v in m["score"].items() if v is not None),
                      f"{m['t_end'] - m['t_begin']:.2f}")
    show(table)


@episodes_app.command("show")
def episodes_show_cmd(
    episode_id: str = typer.Argument(..., help="Episode id (see `taskgames episodes list`)."),
    store: str = typer.Option("episodes", "--store", help="Episode store folder."),
    as_json: bool = typer.Option(False, "--json", help="Print meta.json (with the XML)."),
):
    """Show one episode: its meta, table sizes and objects."""
    import json

    from rich.console import Console
    from rich.table import Table

    from taskgames.record.errors import EpisodeError
    from taskgames.record.store import EpisodeStore

    try:
        ep = EpisodeStore.open(store).get(episode_id)
    except (EpisodeError, KeyError, ValueError) as exc:
        _episodes_fail(exc)
    if as_json:
        typer.echo(json.dumps(ep.meta, indent=1))
        return
    table = Table(title=f"episode {episode_id}", show_header=False)
    table.add_column("key", style="bold")
    table.add_column("value")
    for key, value in ep.meta.items():
        if key == "model_xml":
            value = f"<{len(value)} characters of MJCF>"
        elif key == "objects":
            kinds: dict[str, int] = {}
            for info in value.values():
                kinds[info.get("type", "?")] = kinds.get(info.get("type", "?"), 0) + 1
            value = ", ".join(f"{n} {k}" for k, n in kinds.items())
        table.add_row(key, json.dumps(value) if isinstance(value, dict | list) else str(value))
    for name, t in (("world", ep.world), ("contacts", ep.contacts), ("inputs", ep.inputs)):
        size = (ep.path / f"{name}.parquet").stat().st_size
        table.add_row(f"{name}.parquet", f"{t.num_rows} rows, {size / 1e3:.1f} kB")
    table.add_row("objects logged", str(len(ep.objects())))
    table.add_row("contact pairs", str(len(ep.contact_pairs())))
    Console().print(table)


@episodes_app.command("delete")
def episodes_delete_cmd(
    episode_id: str = typer.Argument(..., help="Episode id to delete."),
    store: str = typer.Option("episodes", "--store", help="Episode store folder."),
    yes: bool = typer.Option(False, "--yes", "-y", help="Do not ask for confirmation."),
):
    """Delete one episode, also one whose files are damaged.

    Atomically: it is moved out of the store, then removed."""
    from taskgames.record.errors import EpisodeError
    from taskgames.record.store import EpisodeStore

    try:
        st = EpisodeStore.open(store)
        st.folder(episode_id)  # KeyError when there is none; its files need not be readable
        if not yes and not typer.confirm(f"delete episode {episode_id} from {store}?"):
            typer.echo("nothing deleted")
            raise typer.Exit(1)
        st.delete(episode_id)
    except (EpisodeError, KeyError, ValueError) as exc:
        _episodes_fail(exc)
    typer.echo(f"deleted {episode_id}")


@app.command("sql")
def sql_cmd(
    query: str = typer.Argument(..., help="SQL over the views episodes, world, contacts, "
                                "inputs (complete episodes; all_episodes, all_world, ... for "
                                "every status), e.g. \"SELECT game, count(*) FROM episodes "
                                "GROUP BY game\"."),
    store: str = typer.Option("episodes", "--store", help="Episode store folder."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON lines instead of a table."),
    max_rows: int = typer.Option(100, "--max-rows", help="Rows to print in the table."),
):
    """Query the episode catalog of a store with SQL (DuckDB)."""
    check_range("--max-rows", max_rows, 1)
    import json

    from rich.table import Table

    from taskgames.record.errors import EpisodeError
    from taskgames.record.scan import describe_skipped
    from taskgames.record.store import EpisodeStore

    skipped: list = []
    try:
        result = EpisodeStore.open(store).sql(query, skipped=skipped)
    except (EpisodeError, ValueError) as exc:
        _episodes_fail(exc)
    if skipped:
        typer.echo(describe_skipped(skipped), err=True)
    rows = result.to_pylist()
    if as_json:
        for row in rows:
            typer.echo(json.dumps(row, default=str))
        return
    table = Table(caption=f"{len(rows)} rows" + (f", first {max_rows} shown"
                                                 if len(rows) > max_rows else ""))
    for name in result.column_names:
        if name == "episode_id" or name.endswith("_id"):
            id_column(table, name, [str(r[name]) for r in rows[:max_rows]])
        else:
            table.add_column(name, overflow="fold")
    for row in rows[:max_rows]:
        table.add_row(*(f"{v:.6g}" if isinstance(v, float) else str(v) for v in row.values()))
    show(table)


@app.command("demo")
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


# --- learn: dynamical systems with features, LASA benchmark (issue 5, docs/learning.md) --------
@app.command("learn")
def learn_cmd(
    demos: list[str] = typer.Option(..., "--demos", help="Demo .csv/.npz files (repeat); "
                                    "`learn-from-games --out DIR` writes DIR/demos.npz."),
    model: ModelName = typer.Option("ext", "--model", help="The model (docs/learning.md)."),
    features: str = typer.Option("", "--features", help="Feature columns, comma-separated."),
    out: str = typer.Option("model.npz", "--out", help="Model file to write (.npz)."),
    n_components: int = typer.Option(6, "--components", "-k",
                                     help="Gaussian components of the mixture."),
    threshold: float = typer.Option(None, "--threshold", help="ThGMM: gate threshold."),
    max_iter: int = typer.Option(None, "--max-iter", help="EM / L-BFGS iterations (at least "
                                 "1; default: the model's)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the initialisation (EM)."),
):
    """Learn a dynamical system (velocity field) from demonstration files."""
    from taskgames.learn.train import train_from_files

    check_range("--components", n_components, 1)
    check_range("--max-iter", max_iter, 1)
    check_out_file("--out", out)
    params: dict = {"n_components": n_components, "random_state": seed}
    if max_iter is not None:
        params["max_iter"] = max_iter
    if model == "th":
        if threshold is None:
            fail("--model th needs --threshold")
        params["threshold"] = threshold
    try:
        m, path, n = train_from_files(demos, model, comma_list(features), out, **params)
    except ValueError as exc:
        fail(exc)
    names = ", ".join(str(f) for f in m.feature_names_) or "none"
    typer.echo(f"{type(m).__name__} from {n} demos ({m.n_dims_}-D state, features: {names}) "
               f"-> {path}")


bench_app = typer.Typer(help="Benchmarks on public data sets.", no_args_is_help=True)


@bench_app.command("lasa")
def bench_lasa_cmd(
    shapes: list[str] = typer.Option(None, "--shapes", help="Shape names (repeat or commas)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of a table."),
    reference: bool = typer.Option(False, "--reference",
                                   help="Also run plain SEDS (1000 it.) and gmr GMM+GMR."),
    n_components: int = typer.Option(6, "--components", "-k",
                                     help="Gaussian components of SEDS."),
    subsample: int = typer.Option(None, "--subsample", help="Train on every N-th sample of "
                                  "each demo (default 5)."),
    max_iter: int = typer.Option(None, "--max-iter", help="L-BFGS-B iterations (default 300)."),
):
    """SEDS on the 26 LASA handwriting shapes: errors, training time, stability."""
    import dataclasses
    import json

    from rich.console import Console

    from taskgames.experiments import lasa

    check_range("--components", n_components, 1)
    check_range("--subsample", subsample, 1)
    check_range("--max-iter", max_iter, 1)
    names = [s for item in shapes or [] for s in comma_list(item)] or list(lasa.SHAPES)
    proto = lasa.Protocol(n_components=n_components)
    if subsample is not None:
        proto = dataclasses.replace(proto, subsample=subsample)
    if max_iter is not None:
        proto = dataclasses.replace(proto, max_iter=max_iter)
    try:
        runs = [lasa.run(names, proto, "seds", progress=not as_json)]
        if reference:
            ref = dataclasses.replace(lasa.REFERENCE_PROTOCOL, n_components=n_components)
            runs.append(lasa.run(names, ref, "seds", progress=not as_json))
            runs.append(lasa.run(names, proto, "gmr-lib", progress=not as_json))
    except ValueError as exc:
        fail(exc)
    if as_json:
        typer.echo(json.dumps(runs if reference else runs[0], indent=2))
        return
    console = Console()
    for r in runs:
        console.print(lasa.table(r))


app.add_typer(bench_app, name="bench")


# --- web: the browser game (issue 7) -------------------------------------------------------------
@app.command("play")
def play_cmd(
    game: GameName = typer.Option("pour-no-spill", "--game", help="The game to serve."),
    port: int = typer.Option(8000, "--port", help="TCP port to listen on (0: any free one)."),
    store: str = typer.Option("episodes", "--store", help="Episode store folder."),
    host: str = typer.Option("127.0.0.1", "--host", help="Address to listen on."),
    trials: int = typer.Option(None, "--trials", help="Trials per player (default: full session)."),
    fps: float = typer.Option(30.0, "--fps", help="Pose frames streamed per second (30..120)."),
    max_players: int = typer.Option(8, "--max-players", help="Players served at once."),
    seed: int = typer.Option(None, "--seed", help="Seed of the session seeds (default: random)."),
    public_host: list[str] = typer.Option(
        None, "--public-host", help="A name players use to reach this server, besides localhost "
        "(repeatable); other Host names are refused (DNS rebinding)."),
):
    """Serve the pouring game in the browser; every trial is recorded into the store."""
    from taskgames.record.errors import EpisodeError
    from taskgames.web.server import serve

    check_range("--port", port, 0, 65535)
    check_range("--trials", trials, 1)
    check_range("--max-players", max_players, 1)

    def ready(url: str) -> None:
        typer.echo(f"taskgames play: {game} at {url}  (episodes go to {store}; Ctrl-C stops)")

    try:
        serve(host=host, port=port, game=game, store=store, n_trials=trials, fps=fps,
              max_players=max_players, seed=seed, public_hosts=tuple(public_host or ()),
              on_ready=ready, log_level="warning")
    except (ValueError, EpisodeError) as exc:
        fail(exc)


# --- robot experiments (issue 6): taskgames experiment pouring|drinking|handover ----------------
experiment_app = typer.Typer(help="The action-model paper's robot experiments (simulated iiwa).",
                             no_args_is_help=True)
app.add_typer(experiment_app, name="experiment")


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
    runs: int = typer.Option(25, help="Runs per approach (at most 40 distinct settings)."),
):
    """Table II: 25 handovers per approach (GeoGMM, ThGMM, ExtGMM) with pushes and a person."""
    from taskgames.experiments import handover

    check_range("--runs", runs, 1, 40, "(5 objects x 2 starts x 4 hands)")
    res = handover.run(seed=seed, out=_experiment_out(out, "handover"), n_runs=runs)
    typer.echo(f"plot: {res['plot']}")


# --- from game demonstrations to a robot that pours the right amount (issue 8) ------------------
@app.command("learn-from-games")
def learn_from_games_cmd(
    store: str = typer.Option("episodes", "--store", help="Episode store with pour-amount games."),
    game: str = typer.Option("pour-amount", "--game", help="The game to learn from."),
    out: str = typer.Option("models", "--out", help="Folder for the models and summary.json."),
    features: str = typer.Option("poured,rate,reserve", "--features",
                                 help="ρ columns: poured[,rate][,reserve][,fill][,remaining] "
                                      "(see docs/pour_amount_robot.md)."),
    n_components: int = typer.Option(12, "--components", "-k",
                                     help="Gaussian components per model."),
    seed: int = typer.Option(0, "--seed", help="Seed of the EM initialisation."),
):
    """Select the pouring segments (Prolog), fit ExtGMM and GeoGMM per container, save them.

    The demonstrations go to OUT/demos.npz, a demo file for `taskgames learn --demos`."""
    from rich.console import Console

    from taskgames.experiments.game_demos import learn_from_games

    check_range("--components", n_components, 1)
    try:
        m = learn_from_games(store, game=game, out=out, n_components=n_components,
                             features=comma_list(features), seed=seed)
    except ValueError as exc:
        fail(exc)
    con = Console()
    con.print(f"pouring segments selected with:\n  {m.query}")
    con.print(f"{len(m.demos)} demonstrations: {m.players()}")
    for c, info in m.summary()["containers"].items():
        con.print(f"  {c}: {info['demos']} demos, {info['samples']} samples, fill levels "
                  f"{info['fill_levels']}, ExtGMM/GeoGMM k={info['ext_components']}")
    con.print(f"models and summary.json in {out}/; the demonstrations in {out}/demos.npz (try "
              f"`taskgames learn --demos {out}/demos.npz --features poured_fraction,rate`)")


@experiment_app.command("pour-amount-robot")
def pour_amount_robot_cmd(
    store: str = typer.Option("episodes", "--store", help="Episode store with pour-amount games."),
    out: str = typer.Option("experiments-out/pour-amount-robot", "--out",
                            help="Folder for models, table.json and the plot."),
    targets: str = typer.Option("20,10,30", "--targets", help="Amounts, comma-separated."),
    features: str = typer.Option("poured,rate,reserve", "--features",
                                 help="ρ columns (see docs/pour_amount_robot.md)."),
    workers: int = typer.Option(None, "--workers", help="Processes (default: CPU count)."),
):
    """The arm pours with ExtGMM and GeoGMM learned from the games, for every fill level."""
    check_range("--workers", workers, 1)
    from taskgames.experiments.pour_amount_robot import run_pour_amount_robot

    try:
        try:
            tg = tuple(int(t) for t in targets.split(",") if t.strip())
        except ValueError as exc:
            raise ValueError(f"--targets must be whole particle counts separated by commas, "
                             f"e.g. 20,10,30; got {targets!r}") from exc
        run_pour_amount_robot(store, out=out, targets=tg, workers=workers,
                              features=comma_list(features))
    except ValueError as exc:
        fail(exc)
