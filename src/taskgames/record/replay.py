"""Replay an episode deterministically from its meta.json and its input stream."""

from __future__ import annotations

import numpy as np

from taskgames.games import get_game
from taskgames.players.base import Observation
from taskgames.players.play import play_trial
from taskgames.record.runner import RecordedEpisode, Recorder, build_meta
from taskgames.sim.hand import HandCommand


class InputReplay:
    """An input source that gives back a recorded input stream (sample and hold)."""

    update_period = 0.01

    def __init__(self, inputs: dict[str, np.ndarray]) -> None:
        self.t = inputs["time"]
        if len(self.t) == 0:
            raise ValueError("the episode has no inputs to replay; it cannot be replayed")
        self.pos, self.quat, self.grip = inputs["target_pos"], inputs["target_quat"], inputs["grip"]
        self._done = False

    def command(self, obs: Observation) -> HandCommand:
        i = int(np.searchsorted(self.t, obs.time, side="right")) - 1
        i = max(i, 0)
        if obs.time >= self.t[-1]:
            self._done = True
        return HandCommand(pos=self.pos[i].copy(), quat=self.quat[i].copy(),
                           grip=float(self.grip[i]))

    def done(self) -> bool:
        return self._done


def replay(episode) -> RecordedEpisode:
    """Re-run ``episode`` (a ``record.Episode``) and record it again.

    The kitchen is rebuilt from the game, its parameters, the condition and the seed in
    meta.json; the recorded inputs drive the hand at the recorded times. With the same MuJoCo
    build the new episode equals the original.
    """
    meta = episode.meta
    game = get_game(meta["game"], **meta.get("game_params", {}))
    rng = np.random.default_rng(meta["seed"])
    kitchen = game.make_kitchen(meta["condition"], rng=rng)
    kitchen.settle()
    tol = {k: v for k, v in meta["tolerances"].items() if not k.startswith(("target", "grip"))}
    rec = Recorder(kitchen, tolerances=tol)
    rec.step(kitchen)
    src = InputReplay(episode.input_states())
    status = play_trial(kitchen, src, duration_limit=game.duration_limit,
                        on_command=rec.command, on_step=rec.step)
    world, contacts, inputs = rec.tables()
    new = build_meta(game, meta["condition"], meta["trial"], player=meta["player"],
                     seed=meta["seed"], kitchen=kitchen, tolerances={**meta["tolerances"]},
                     t_begin=rec.t_begin,
                     status="complete" if status == "complete" else "failed",
                     score=game.score(kitchen.particle_counts(), meta["condition"]),
                     session_seed=meta.get("session_seed", 0), episode=meta["episode_id"])
    return RecordedEpisode(new, world, contacts, inputs)
