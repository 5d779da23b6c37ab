"""The headless trial loop: an input source drives the hand of a kitchen at 1 kHz."""

from __future__ import annotations

from collections.abc import Callable

from taskgames.players.base import InputSource, Observation
from taskgames.sim.hand import HandCommand
from taskgames.sim.kitchen import Kitchen


def observe(kitchen: Kitchen) -> Observation:
    """What a person sees of the kitchen now."""
    hp, hq = kitchen.hand.pose(kitchen.data)
    cp, cq = kitchen.container_pose()
    counts = kitchen.particle_counts((cp, cq))
    return Observation(time=kitchen.time, hand_pos=hp, hand_quat=hq, container_pos=cp,
                       container_quat=cq, holding=kitchen.hand.holding, **counts)


def play_trial(
    kitchen: Kitchen,
    source: InputSource,
    *,
    duration_limit: float = 20.0,
    on_command: Callable[[float, HandCommand], None] | None = None,
    on_step: Callable[[Kitchen], None] | None = None,
    tail: float = 0.5,
) -> str:
    """Run one trial until the source is done (plus ``tail`` s for the mix to come to rest).

    ``on_command(time, cmd)`` is called whenever the source decides (the input stream);
    ``on_step(kitchen)`` after every physics step (the monitors). Returns ``"complete"`` or
    ``"timeout"`` when ``duration_limit`` seconds of simulated time ran out first.
    """
    dt = kitchen.model.opt.timestep
    every = max(1, int(round(source.update_period / dt)))
    t_end = kitchen.time + duration_limit
    cmd = None
    step = 0
    tail_steps = None
    while True:
        if step % every == 0 and tail_steps is None:
            cmd = source.command(observe(kitchen))
            if on_command is not None:
                on_command(kitchen.time, cmd)
            if source.done():
                tail_steps = int(round(tail / dt))
        kitchen.step(cmd)
        if on_step is not None:
            on_step(kitchen)
        step += 1
        if tail_steps is not None:
            tail_steps -= 1
            if tail_steps <= 0:
                return "complete"
        if kitchen.time >= t_end:
            return "timeout"
