"""EpisodeWriter: the monitors of one model bundled, and their tables written as an episode."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import mujoco
import pyarrow as pa

from taskgames.record.contact_monitor import ContactMonitor
from taskgames.record.episode import write_episode
from taskgames.record.input_log import InputLog
from taskgames.record.tolerances import resolve_tolerances
from taskgames.record.world_monitor import WorldMonitor

_ALL = ("pos", "quat", "lin_vel", "ang_vel", "bbox", "force", "torque", "normal",
        "target_pos", "target_quat", "grip")


class EpisodeWriter:
    """World monitor, contact monitor and input log of one model, written as one episode.

    Parameters
    ----------
    model : mujoco.MjModel
    objects : dict name -> list of body names, optional
        As for :class:`WorldMonitor`.
    tolerances : dict, optional
        Overrides of any ``DEFAULT_TOLERANCES`` key; all of them go into ``meta["tolerances"]``.
    ignore : sequence of (pattern, pattern)
        Object pairs the contact monitor skips.

    Examples
    --------
    >>> w = EpisodeWriter(model, tolerances={"pos": 1e-3})
    >>> for _ in range(n):
    ...     w.input(data.time, target_pos, target_quat, grip)
    ...     mujoco.mj_step(model, data)
    ...     w.sample(data)
    >>> eid = w.add_to(store, meta)   # meta without tolerances / t_begin / t_end
    """

    def __init__(self, model: mujoco.MjModel, *, objects: Mapping[str, Sequence[str]] | None
                 = None, tolerances: Mapping[str, float] | None = None,
                 ignore: Sequence[tuple[str, str]] = ()):
        self.tolerances = resolve_tolerances(tolerances, _ALL)
        self.world = WorldMonitor(model, objects=objects, tolerances=self.tolerances)
        self.contacts = ContactMonitor(model, objects=objects, tolerances=self.tolerances,
                                       ignore=ignore)
        self.inputs = InputLog(tolerances=self.tolerances)
        self.t_begin: float | None = None
        self.t_end: float | None = None

    def sample(self, data: mujoco.MjData) -> None:
        """Record the state after a physics step."""
        if self.t_begin is None:
            self.t_begin = float(data.time)
        self.t_end = float(data.time)
        self.world.sample(data)
        self.contacts.sample(data)

    def input(self, time: float, target_pos, target_quat, grip: float) -> None:
        """Record the input source's command."""
        self.inputs.append(time, target_pos, target_quat, grip)

    def tables(self) -> tuple[pa.Table, pa.Table, pa.Table]:
        """(world, contacts, inputs) tables so far."""
        return self.world.table(), self.contacts.table(), self.inputs.table()

    def meta(self, meta: Mapping[str, Any]) -> dict[str, Any]:
        """``meta`` completed with ``tolerances``, ``t_begin`` and ``t_end`` (unless given)."""
        if self.t_begin is None:
            raise ValueError("nothing was sampled; call sample(data) after each physics step")
        out = dict(meta)
        out.setdefault("tolerances", dict(self.tolerances))
        out.setdefault("t_begin", self.t_begin)
        out.setdefault("t_end", self.t_end)
        return out

    def write(self, directory: Path | str, meta: Mapping[str, Any]) -> Path:
        """Write the episode into ``directory`` (see :func:`write_episode`)."""
        return write_episode(directory, self.meta(meta), *self.tables())

    def add_to(self, store, meta: Mapping[str, Any]) -> str:
        """Add the episode to an :class:`EpisodeStore` atomically; returns its id."""
        return store.add(self.meta(meta), *self.tables())
