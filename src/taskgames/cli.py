"""The `taskgames` command line: one sub-command per job.

Each job's implementation lives in its layer; this module only parses arguments and wires them.
"""

from __future__ import annotations

import logging

import typer

app = typer.Typer(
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


# --- commands are added below, one block per job ------------------------------------------------


# --- analysis: the HTML report (issue 4) ---------------------------------------------------------
@app.command("report")
def report_cmd(
    store: str = typer.Option("episodes", "--store", help="Episode store directory."),
    out: str = typer.Option("report.html", "--out", help="HTML file to write."),
    seed: int = typer.Option(0, "--seed", help="Seed of the trajectory clustering."),
    section: list[str] = typer.Option(
        [], "--section", help="Extra section TITLE=FILE.html (repeatable), appended verbatim."
    ),
):
    """Analyse the store and write one self-contained HTML report (figures 5-10, findings)."""
    from pathlib import Path

    from taskgames.analysis.pipeline import report_from_store

    extra = []
    for s in section:
        title, sep, path = s.partition("=")
        if not sep or not Path(path).is_file():
            raise typer.BadParameter(f"--section must be TITLE=FILE.html with an existing file, "
                                     f"got {s!r}")
        extra.append((title, Path(path).read_text(encoding="utf-8")))
    try:
        path = report_from_store(store, out, seed=seed, extra_sections=extra)
    except (ValueError, RuntimeError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(code=2) from exc
    typer.echo(str(Path(path).resolve()))
