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
