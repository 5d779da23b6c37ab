"""Timelines and the knowledge base: ``query``, ``index``, ``stats``."""

from __future__ import annotations

import typer

from taskgames.commands._display import answer_table, plural, show, stats_tables
from taskgames.commands._options import (
    IncludeFlaggedOption,
    IncludePracticeOption,
    StoreOption,
    StrictOption,
    WhereOption,
    exit_if_strict,
    fail,
    query_filters,
    where_option,
)


def query_cmd(
    goal: str = typer.Argument(..., help='A Prolog goal, e.g. "holds_tt(held(hand, mug), I, TL)".'),
    store: StoreOption = "episodes",
    where: WhereOption = None,
    rules: list[str] = typer.Option([], "--rules", help="Rule file (.pl clauses) to load."),
    as_json: bool = typer.Option(False, "--json", help="Print the answers as JSON."),
    timeout: float = typer.Option(5.0, "--timeout", help="Time limit of the query (s)."),
    all_proofs: bool = typer.Option(False, "--all", help="Keep repeated answers (one per proof)."),
    limit: int = typer.Option(100_000, "--limit", help="Stop after this many answers."),
    strict: StrictOption = False,
    include_flagged: IncludeFlaggedOption = False,
    include_practice: IncludePracticeOption = False,
    plot: str = typer.Option(None, "--plot", help="Also draw the answers' intervals as a "
                             "timeline chart (episodes x fluents) into this PNG/SVG/PDF file."),
):
    """Run a Prolog query over the episodes' timelines; print a table of bindings.

    The query is untrusted: allowlisted, run in a locked-down worker process. Answers are shown
    in time order per timeline; --json keeps the engine's order and every digit. Damaged
    episodes are skipped and named.
    """
    import json as _json

    from taskgames.kb.errors import QueryError, check_goal, check_limit, check_timeout
    from taskgames.kb.isolated import prestart

    def refuse(exc: QueryError) -> None:
        fail(exc, kind=exc.kind)

    if plot is not None:
        check_plot_file(plot)
    try:  # bad parameters are refused before the store is read
        check_goal(goal), check_timeout(timeout), check_limit(limit)
        filters = query_filters(where, rules)
    except QueryError as exc:
        refuse(exc)
    prestart()  # its engine starts while the code below is imported and the store checked

    from taskgames.kb import KnowledgeBase
    from taskgames.record.errors import EpisodeError
    from taskgames.record.scan import describe_skipped
    try:
        # One query per process: value rows as text beat reading every index to fill them.
        kb = KnowledgeBase.from_store(store, where=filters, rules=rules,
                                      rows_by_reference=False, include_flagged=include_flagged,
                                      include_practice=include_practice)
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
    if plot is not None:
        from taskgames.analysis.timeline_chart import save_timeline_chart

        typer.echo(f"chart: {save_timeline_chart(answers, plot, title=goal)}", err=True)
    exit_if_strict(strict, kb.skipped)


def check_plot_file(path: str) -> None:
    """``--plot FILE``: a writable file whose suffix names a format matplotlib writes."""
    from taskgames.commands._options import check_out_file

    if not path.lower().endswith((".png", ".svg", ".pdf")):
        fail(f"--plot {path!r} must end in .png, .svg or .pdf")
    check_out_file("--plot", path)


def warm_facts_cache(store: str, where: dict | None = None) -> None:
    """Write and compile the facts cache of the store's selection now (``index``, and
    ``collect`` at its end), so that the first query after them is a cached load.
    """
    import time

    from taskgames.kb import KnowledgeBase, QueryError
    from taskgames.record.errors import EpisodeError

    t0 = time.perf_counter()
    try:
        kb = KnowledgeBase.from_store(store, where=where, progress=False)
        n = len(kb)
        kb.close()
        typer.echo(f"facts cache of {n} timelines ready in {time.perf_counter() - t0:.1f} s")
    except (QueryError, OSError, ValueError, EpisodeError) as exc:  # a query retries
        typer.echo(f"facts cache not built ({exc}); the first query builds it", err=True)


def index_cmd(
    store: StoreOption = "episodes",
    where: WhereOption = None,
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
        warm_facts_cache(store, where_option(where))
    for name, why in rep.skipped:
        typer.echo(f"skipped {name}: {why}")
    for name, why in rep.unsaved:
        typer.echo(f"not saved {name}: {why}")


def stats_cmd(
    store: StoreOption = "episodes",
    where: WhereOption = None,
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object per episode."),
    strict: StrictOption = False,
    include_flagged: IncludeFlaggedOption = False,
    include_practice: IncludePracticeOption = False,
):
    """The paper's questions per episode: spilled, on the maker, pancake, pour height/angle.

    One table per game (units in the headers; docs/timelines.md defines each column). Damaged
    episodes are skipped and named on stderr, and so are how many flagged and practice
    episodes were left out.
    """
    import json as _json

    import pyarrow as pa

    from taskgames.record.errors import EpisodeError
    from taskgames.record.quality import excluded_reasons, exclusion_summary, usable_where
    from taskgames.record.scan import describe_skipped
    from taskgames.timeline.stats import STATS_SCHEMA, episode_stats
    from taskgames.timeline.store import iter_store

    skipped: list = []
    include = {"include_flagged": include_flagged, "include_practice": include_practice}
    try:
        # stats_table(store, where=...), keeping what was skipped
        episodes = iter_store(store, usable_where(where_option(where), **include),
                              skipped=skipped)
        table = pa.Table.from_pylist([episode_stats(ep) for ep in episodes], schema=STATS_SCHEMA)
        left_out = exclusion_summary(excluded_reasons(store, where_option(where), **include))
    except (ValueError, EpisodeError) as exc:
        fail(exc)
    if skipped:
        typer.echo(describe_skipped(skipped), err=True)
    if left_out:
        typer.echo(left_out, err=True)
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
    exit_if_strict(strict, skipped)


def register(app: typer.Typer) -> None:
    """Add this group's commands to ``app``."""
    app.command("query")(query_cmd)
    app.command("index")(index_cmd)
    app.command("stats")(stats_cmd)
