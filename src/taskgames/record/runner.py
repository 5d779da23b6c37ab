"""Play one trial with the monitors on and turn it into an episode (meta + tables).

This is where the layers meet for headless runs: a game builds the kitchen, an input source
(a simulated player, or a replay of recorded inputs) drives the hand, and the world and contact
monitors plus the input log record every step.
"""

from __future__ import annotations

import hashlib
import logging
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import pyarrow as pa

import taskgames
from taskgames.games import Game, Trial, get_game
from taskgames.players import PLAYERS
from taskgames.players.play import play_trial
from taskgames.record.contact_monitor import ContactMonitor
from taskgames.record.input_log import InputLog
from taskgames.record.meta import now_iso
from taskgames.record.schema import SCHEMA_VERSION
from taskgames.record.tolerances import resolve_tolerances
from taskgames.record.world_monitor import WorldMonitor
from taskgames.sim.hand import HandCommand
from taskgames.sim.kitchen import Kitchen, SimulationError

log = logging.getLogger(__name__)

# Inputs are logged exactly (they are few: one decision per 10 ms) so that replays are exact.
_INPUT_TOL = {"target_pos": 0.0, "target_quat": 0.0, "grip": 0.0}


@dataclass(frozen=True)
class RecordedEpisode:
    """An episode in memory: ``meta`` (dict per META_KEYS) and the three tables."""

    meta: dict[str, Any]
    world: pa.Table
    contacts: pa.Table
    inputs: pa.Table


def episode_id(game: str, seed: int, trial: int, player: str) -> str:
    """A stable, readable id: game, trial index and a short hash of what makes it unique."""
    h = hashlib.sha1(f"{game}|{seed}|{trial}|{player}".encode()).hexdigest()[:8]
    return f"{game}-s{seed}-t{trial:03d}-{h}"


def trial_seed(session_seed: int, trial_index: int) -> int:
    """The seed of one trial's Generator, derived from the session seed (independent streams)."""
    ss = np.random.SeedSequence([session_seed, trial_index])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


class Recorder:
    """The monitors of one kitchen: call :meth:`step` after every physics step."""

    def __init__(self, kitchen: Kitchen, *, tolerances: dict | None = None) -> None:
        self.kitchen = kitchen
        tol = resolve_tolerances(tolerances, ("pos", "quat", "lin_vel", "ang_vel", "bbox",
                                              "force", "torque", "normal"))
        self.tolerances = tol
        world_tol = {k: tol[k] for k in ("pos", "quat", "lin_vel", "ang_vel", "bbox")}
        contact_tol = {k: tol[k] for k in ("force", "torque", "normal")}
        self.world = WorldMonitor(kitchen.model, tolerances=world_tol)
        self.contacts = ContactMonitor(kitchen.model, tolerances=contact_tol)
        self.inputs = InputLog(tolerances=_INPUT_TOL)
        self.t_begin = kitchen.time

    def command(self, t: float, cmd: HandCommand) -> None:
        self.inputs.append(t, cmd.pos, cmd.quat, cmd.grip)

    def step(self, kitchen: Kitchen) -> None:
        self.world.sample(kitchen.data)
        self.contacts.sample(kitchen.data)

    def tables(self) -> tuple[pa.Table, pa.Table, pa.Table]:
        self.world.flush()
        self.contacts.flush()
        return self.world.table(), self.contacts.table(), self.inputs.table()


def record_trial(
    game: Game | str,
    trial: Trial,
    *,
    player: str = "scripted",
    session_seed: int = 0,
    tolerances: dict | None = None,
    player_kwargs: dict | None = None,
) -> RecordedEpisode:
    """Play ``trial`` of ``game`` with a simulated player and record it.

    The trial's Generator is seeded from ``(session_seed, trial.index)``, so a trial gives the
    same episode whichever process plays it and in whichever order.
    """
    game = get_game(game) if isinstance(game, str) else game
    if player not in PLAYERS:
        raise ValueError(f"unknown player {player!r}; choose one of {sorted(PLAYERS)}")
    condition = game.check_condition(trial.condition)
    seed = trial_seed(session_seed, trial.index)
    rng = np.random.default_rng(seed)
    kitchen = game.make_kitchen(condition, rng=rng)
    kitchen.settle()
    source = PLAYERS[player](kitchen, trial_index=trial.index, rng=rng,
                             target=game.target_amount(condition), **(player_kwargs or {}))
    rec = Recorder(kitchen, tolerances=tolerances)
    rec.step(kitchen)
    try:
        status = play_trial(kitchen, source, duration_limit=game.duration_limit,
                            on_command=rec.command, on_step=rec.step)
    except SimulationError as exc:
        # Keep what was recorded up to the failure, marked failed, so nothing is lost silently.
        log.warning("trial %d %s: %s", trial.index, condition, exc)
        status = "failed"
    counts = kitchen.particle_counts()
    world, contacts, inputs = rec.tables()
    meta = build_meta(game, condition, trial.index, player=player, seed=seed, kitchen=kitchen,
                      tolerances={**rec.tolerances, **_INPUT_TOL}, t_begin=rec.t_begin,
                      status="complete" if status == "complete" else "failed",
                      score=game.score(counts, condition), session_seed=session_seed)
    log.debug("trial %d %s: %s", trial.index, condition, meta["score"])
    return RecordedEpisode(meta, world, contacts, inputs)


def build_meta(game: Game, condition: dict, trial: int, *, player: str, seed: int,
               kitchen: Kitchen, tolerances: dict, t_begin: float, status: str, score: dict,
               session_seed: int, episode: str | None = None) -> dict[str, Any]:
    """meta.json of an episode recorded from ``kitchen`` (see ``record.schema.META_KEYS``)."""
    return {
        "schema_version": SCHEMA_VERSION,
        "episode_id": episode or episode_id(game.name, session_seed, trial, player),
        "game": game.name,
        "condition": dict(condition),
        "trial": int(trial),
        "player": player,
        "seed": int(seed),
        "session_seed": int(session_seed),
        "versions": {"taskgames": taskgames.__version__, "mujoco": mujoco.__version__,
                     "numpy": np.__version__},
        "model_xml": kitchen.spec.to_xml(),
        "timestep": float(kitchen.model.opt.timestep),
        "tolerances": {k: float(v) for k, v in tolerances.items()},
        "objects": kitchen.objects_meta(),
        "t_begin": float(t_begin),
        "t_end": float(kitchen.time),
        "status": status,
        "score": {k: v for k, v in score.items()},
        "created": now_iso(),
        "game_params": game_params(game),
    }


def game_params(game: Game) -> dict:
    """The constructor arguments that rebuild ``game`` (for replay)."""
    keys = ("n_particles", "trials_per_level", "trials_per_container", "target")
    return {k: getattr(game, k) for k in keys if hasattr(game, k)}
