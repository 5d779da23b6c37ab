"""Collection on a Ray cluster: one Ray task per trial, each storing its episode itself.

``collect(..., ray=ADDRESS)`` (``taskgames collect --ray ADDRESS``) hands the trials it has to
play to :func:`play_on_ray`. Each trial is one Ray task (one CPU) that plays the trial exactly
as a local worker process does (``collect.play_one``: same seeds, same code) and writes the
episode into the store itself, so the store must be on storage that every node sees at the
same path (NFS, a cluster file system; on one machine any folder). Only the small summary row
travels back to the driver. Episodes are bit-identical to those of a local collect with the
same seed (tests/record/test_ray_collect.py compares the Parquet tables and meta).

Ray is imported here only, and this module only when ``ray`` is given: without the option
nothing imports Ray. Ray is an optional extra: ``pip install 'taskgames[ray]'``.
"""

from __future__ import annotations

import logging
import os
import re
import socket
from collections.abc import Callable, Sequence
from pathlib import Path

from taskgames.games import Game

log = logging.getLogger(__name__)

LOCAL = "local"
"""``ray=LOCAL`` starts a private Ray instance on this machine for the run (no ``ray start``)."""


# HOST:PORT (HOST a name, IPv4 or [IPv6]), optionally behind ray://; Ray Client's port may be
# left out. Checked here rather than left to Ray: how Ray reports a malformed address changes
# between its versions (2.40 said "Invalid address format", 2.61 tries to connect and reports
# a missing token), so only a check of our own gives the same one-line fix for every version.
_ADDRESS = re.compile(r"(?P<client>ray://)?(?P<host>[A-Za-z0-9._-]+|\[[0-9A-Fa-f:.]+\])"
                      r"(?::(?P<port>[0-9]{1,5}))?")


def check_address(address: str) -> str:
    """``address`` if it has a form :func:`connect` accepts (``auto``, :data:`LOCAL`,
    ``HOST:PORT``, ``ray://HOST[:PORT]``); otherwise a RuntimeError naming it (cut to 80
    characters) and the forms that work.
    """
    if address in ("auto", LOCAL):
        return address
    m = _ADDRESS.fullmatch(address) if len(address) <= 300 else None
    port = m and m.group("port")
    if m and (port or m.group("client")) and (not port or 0 < int(port) < 65536):
        return address
    raise RuntimeError(f"--ray {address!r:.80} is not a Ray address; pass auto, HOST:PORT of "
                       f"the head node (e.g. 10.0.0.5:6379), ray://HOST:10001 or {LOCAL}")


def _ray():
    try:
        import ray
    except ImportError as exc:  # pragma: no cover - the extra is installed by `make test`
        raise RuntimeError("--ray needs Ray: pip install 'taskgames[ray]' (or 'ray>=2.40') on "
                           "this machine and on every node of the cluster") from exc
    return ray


def connect(address: str, *, num_cpus: int | None = None) -> bool:
    """Connect this process to the Ray cluster at ``address`` (``"auto"``: the one started
    on this machine with ``ray start``; ``host:port`` of a head node; ``ray://host:10001``
    through Ray Client; :data:`LOCAL`: a new private instance with ``num_cpus`` CPUs).

    Returns True when this call connected (the caller then calls ``ray.shutdown()``), False
    when Ray was already initialised in this process (that connection is used as it is).
    """
    check_address(address)
    ray = _ray()
    if ray.is_initialized():
        return False
    try:
        if address == LOCAL:
            # "local": a new instance even where `ray start` runs one
            ray.init(address="local", num_cpus=num_cpus, include_dashboard=False)
        else:
            ray.init(address=address)
    except ValueError as exc:  # Ray's "Invalid address format" and relatives
        raise RuntimeError(
            f"--ray {address!r:.80} is not a Ray address ({str(exc)[:200]}); pass auto, "
            f"HOST:PORT of the head node, ray://HOST:10001 or {LOCAL}") from exc
    except ConnectionError as exc:
        raise RuntimeError(
            f"no Ray cluster at {address!r} ({exc}); start one with `ray start --head` on the "
            "head node (and `ray start --address HEAD:6379` on the others), or pass --ray "
            f"{LOCAL} for a private instance on this machine") from exc
    return True


def _trial_task(play: Callable[..., dict], game: Game, trial, player: str, seed: int,
                store: str, on_added: Callable[[Path], object] | None) -> dict:
    """Body of one Ray task: ``play`` the trial and store it (on whichever node runs it)."""
    if not Path(store).is_dir():
        raise FileNotFoundError(
            f"the store {store!r} is not visible on node {socket.gethostname()}: with --ray the "
            "store must be on storage that all nodes share, at the same path")
    return play(game, trial, player, seed, store, on_added)


def play_on_ray(
    address: str,
    play: Callable[..., dict],
    game: Game,
    trials: Sequence,
    player: str,
    seed: int,
    store: str | Path,
    on_added: Callable[[Path], object] | None = None,
    *,
    workers: int | None = None,
    progress: bool = True,
) -> list[dict]:
    """Play ``trials`` (``Trial`` objects of ``game``) as Ray tasks on the cluster at
    ``address`` (see :func:`connect`) and return their summary rows in trial order.

    Each task calls ``play(game, trial, player, seed, store, on_added)``: what a
    local worker process runs (``collect.play_one``, passed in by ``collect``, so that this
    module does not import ``collect``).

    At most ``workers`` trials are in flight at once (default: all; Ray runs as many as the
    cluster has CPUs, one CPU per task). With :data:`LOCAL`, ``workers`` is also the number of
    CPUs of the private instance (default: this machine's). The store path is made absolute
    here; every node must see it (see the module docstring). A Ray instance this call
    started is shut down before it returns, also on errors and Ctrl-C.
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    ray = _ray()
    store = str(Path(store).resolve())
    trials = list(trials)
    if not trials:
        return []
    owned = connect(address, num_cpus=workers or os.cpu_count() or 1)
    try:
        task = ray.remote(num_cpus=1)(_trial_task)
        log.info("Ray: %d trials on %s CPUs", len(trials),
                 ray.cluster_resources().get("CPU", "?"))
        limit = workers or len(trials)
        pending = list(trials)
        running: list = []
        out: list[dict] = []
        columns = ("[progress.description]{task.description}", BarColumn(),
                   MofNCompleteColumn(), TimeElapsedColumn())
        with Progress(*columns, disable=not progress) as bar:
            bt = bar.add_task(f"{game.name} ({player}, Ray)", total=len(trials))
            while pending or running:
                while pending and len(running) < limit:
                    t = pending.pop(0)
                    running.append(task.remote(play, game, t, player, seed, store,
                                               on_added))
                done, running = ray.wait(running, num_returns=1)
                for ref in done:
                    try:
                        out.append(ray.get(ref))
                    except ray.exceptions.RayTaskError as exc:
                        # The trial's own exception (e.g. the store not visible on a node).
                        cause = exc.as_instanceof_cause()
                        for ref2 in running:
                            ray.cancel(ref2)
                        raise cause from None
                    bar.advance(bt)
        out.sort(key=lambda r: r["trial"])
        return out
    finally:
        if owned:
            ray.shutdown()
