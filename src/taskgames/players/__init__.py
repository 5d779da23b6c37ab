"""Simulated players and the input-source seam shared with the browser game."""

from taskgames.players.base import InputSource, Observation
from taskgames.players.scripted import PLAYERS, PlayerParams, ScriptedPlayer, tilt_quat

__all__ = ["PLAYERS", "InputSource", "Observation", "PlayerParams", "ScriptedPlayer", "tilt_quat"]
