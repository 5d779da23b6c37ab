"""Simulated players for headless runs: parametric, noisy, closed-loop, adapting.

A ``ScriptedPlayer`` plays one trial as a person would: reach the container from the side,
close the hand, lift, carry it over the pancake maker, tilt while *watching the mix flow*,
tilt back, put the container back where it was, let go, withdraw.

What rests on this model (results built on simulated players must say so):

* **Closed loop on what a person sees.** While pouring, the player watches the outflow (the drop
  of particles in the container over the last ``flow_window``, 0.2 s). It tilts further while
  the flow is below its ``desired_flow`` and backs off when it exceeds it, so a thick mix ends
  at a steeper angle. Lifting the container, the player sees how the mix moves in it and judges
  how runny it is: modelled as the true runniness ``(8 - level) / 7`` plus Gaussian noise whose
  spread shrinks with experience (``perception_noise * (1 - e) + perception_floor``). It then
  pours from lower down, by up to ``runny_drop`` for the runniest mix (the paper's hypothesis);
  a flow burst larger than wanted while pouring also reads as runny and lowers the container
  further. In pour-amount it pours at half the flow and stops when the particles that left the
  container reach the target minus what it expects still to come: the flow times its reaction
  time plus the time to tilt back below the angle at which the flow started (it remembers that
  angle). Through a bottle's neck it tilts 30° further, expects less to follow, and waits twice
  as long.
* **Learning over trials.** With the trial index ``i`` the experience
  ``e = 1 - exp(-i / learn_tau)`` grows; carrying height shrinks by ``height_shrink * e`` and
  moves get faster by ``speed_gain * e`` (the paper saw duration and height decrease over the
  session). Experience depends on the trial index only, so trials can be played in parallel
  processes and replayed one by one.
* **Noise.** Ornstein–Uhlenbeck noise on the target position (``noise_pos``, m) and tilt
  (``noise_tilt``, degrees), from the player's ``numpy.random.Generator``.

Every tuning value is a field of :class:`PlayerParams` (a variant such as :func:`noisy_params`
changes any of them).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from taskgames.players.base import Observation
from taskgames.sim.hand import HandCommand
from taskgames.sim.kitchen import MAKER_POS, Kitchen


@dataclass(frozen=True)
class PlayerParams:
    """Parameters of a simulated player (SI units; angles in degrees)."""

    carry_height: float = 0.2
    """Container bottom above the maker plate while pouring, before any learning (m)."""
    max_tilt: float = 120.0
    tilt_speed: float = 45.0
    """Degrees per second while tilting towards the wanted flow."""
    untilt_speed: float = 150.0
    hold_time: float = 1.5
    """Seconds at the largest tilt without reaching the goal before giving up."""
    move_speed: float = 0.35
    desired_flow: float = 45.0
    """Particles per second the player aims for."""
    runny_drop: float = 0.07
    perception_noise: float = 0.3
    """Spread of the judged runniness (0 thick .. 1 runny) before any experience."""
    reaction_time: float = 0.1
    learn_tau: float = 12.0
    height_shrink: float = 0.35
    noise_pos: float = 0.003
    noise_tilt: float = 1.5
    leave_behind: int = 2
    """pour-no-spill: stop once at most this many particles are left in the container."""
    careful_from: float = 80.0
    """pour-amount: tilt angle from which the player slows down while nothing flows yet (the
    mix slides out all at once when the wall it rests on gets steep enough, so a careful pourer
    creeps up to that angle). Through a neck, 30° further."""
    careful_speed: float = 15.0
    """pour-amount: degrees per second while creeping up to the pouring angle."""
    hold_flow: bool = False
    """pour-amount: hold the tilt while the flow is about the wanted one (False: creep on at
    ``careful_speed`` until it is time to stop)."""
    empty_tilt: float = 170.0
    """Largest tilt of a bottle that is to be emptied: the shoulder holds the last particles
    until the bottle is nearly upside down."""
    speed_gain: float = 0.5
    """Moves get faster by ``speed_gain * e`` with experience ``e``."""
    grasp_height: float = 0.45
    """Where the hand grasps the container, as a fraction of its height."""
    neck_tilt: float = 30.0
    """Degrees a bottle is turned further than a mug (largest and careful tilt): through a neck
    the mix only runs once the bottle is well past horizontal."""
    neck_anticipation: float = 0.7
    """Through a neck the flow stops almost at once: the reaction time expected to pour on is
    this fraction of ``reaction_time``."""
    neck_hold: float = 2.0
    """Through a neck the player waits this many times ``hold_time`` at the largest tilt."""
    stream_tilt: float = 60.0
    """Tilt (degrees) from which the player keeps the opening over the middle of the maker."""
    side_offset: float = 0.16
    """How far beside the container the hand approaches and withdraws (m)."""
    lift_clearance: float = 0.03
    """Height above the table the container is lifted to, and returned at (m)."""
    put_down_height: float = 0.004
    """Height above its place at which the container is lowered and let go (m)."""
    arrive_tolerance: float = 0.012
    """Distance of the hand from a waypoint at which it counts as arrived (m)."""
    phase_timeout: float = 6.0
    """Seconds a move may take before the player goes on anyway."""
    grasp_settle: float = 0.25
    """Seconds the hand holds the container before lifting."""
    grasp_timeout: float = 1.5
    """Seconds after which a failed grasp is tried again from the side."""
    drip_wait: float = 0.4
    """Seconds without a particle leaving after tilting back before the container goes home."""
    untilt_timeout: float = 3.0
    """Most seconds waited over the maker after tilting back."""
    release_time: float = 0.4
    """Seconds the open hand stays before withdrawing."""
    flow_window: float = 0.2
    """Seconds over which the outflow is watched."""
    flow_low: float = 0.7
    """Tilt further while the flow is below this fraction of the wanted flow."""
    flow_high: float = 1.3
    """Back off while the flow is above this fraction of the wanted flow."""
    back_off: float = 0.5
    """Backing off, the tilt speed is this fraction of ``tilt_speed``."""
    amount_flow: float = 0.5
    """pour-amount: the fraction of ``desired_flow`` a careful pourer wants."""
    runny_burst: float = 1.5
    """A peak flow of ``(1 + runny_burst)`` times the wanted one reads as the runniest mix."""
    perception_floor: float = 0.1
    """Spread of the judged runniness left with full experience."""
    pour_timeout: float = 12.0
    """Most seconds of pouring."""
    noise_tau: float = 0.3
    """Correlation time of the Ornstein–Uhlenbeck noise (s)."""


def tilt_quat(angle_deg: float) -> np.ndarray:
    """Hand quaternion (w, x, y, z), (4,), tilting the container's top to +y by ``angle_deg``."""
    a = -math.radians(angle_deg) / 2
    return np.array([math.cos(a), math.sin(a), 0.0, 0.0])


class ScriptedPlayer:
    """A simulated player for one trial (see the module docstring).

    Parameters
    ----------
    kitchen : Kitchen
        The scene of the trial (for the geometry a person would know by looking).
    trial_index : int
        0-based index of the trial in the session (drives learning).
    rng : numpy.random.Generator
    target : int or None
        Particles to pour (pour-amount) or None (pour everything, pour-no-spill).
    params : PlayerParams
    """

    update_period = 0.01

    def __init__(self, kitchen: Kitchen, *, trial_index: int, rng: np.random.Generator,
                 target: int | None = None, params: PlayerParams | None = None) -> None:
        self.p = params or PlayerParams()
        self.rng = rng
        self.target = target
        e = 1.0 - math.exp(-trial_index / self.p.learn_tau)
        self.experience = e
        self.carry_height = self.p.carry_height * (1.0 - self.p.height_shrink * e)
        self.speed = self.p.move_speed * (1.0 + self.p.speed_gain * e)
        c = kitchen.container
        self.grasp_z = self.p.grasp_height * c.height
        self.lip = c.height - self.grasp_z
        start, _ = kitchen.container_pose()
        self.home = start + np.array([0.0, 0.0, self.grasp_z])
        self.plate_z = MAKER_POS[2] + kitchen.maker.plate_top
        self.n0 = kitchen.liquid.n
        self._phase = "approach"
        self._phase_t = 0.0
        self._target = None
        self._tilt = 0.0
        self._grip = 0.0
        self._drop = 0.0
        self._judged = 0.0
        self._viscosity = kitchen.liquid.viscosity
        self._hist: deque[tuple[float, int]] = deque()
        self._peak_rate = 0.0
        self._max_tilt_t: float | None = None
        self._noise = np.zeros(4)
        self._noise_scale = np.array([self.p.noise_pos] * 3 + [self.p.noise_tilt])
        self._noise_dt: float | None = None  # the dt of the kept noise factors
        self._done = False
        self._last_count = -1
        self._onset: float | None = None
        self._still_since = 0.0
        # A narrow neck stops the flow almost at once when the player tilts back.
        self.anticipation = p_react = self.p.reaction_time
        self.max_tilt = self.p.max_tilt
        self.hold_time = self.p.hold_time
        neck = kitchen.container.opening_half_width is not None
        if neck:
            self.anticipation = self.p.neck_anticipation * p_react
            self.hold_time = self.p.neck_hold * self.p.hold_time
            # Through a neck the mix only runs once the bottle is turned well past horizontal.
            self.max_tilt = self.p.max_tilt + self.p.neck_tilt
            if target is not None and target >= self.n0:
                self.max_tilt = max(self.max_tilt, self.p.empty_tilt)
        self.careful_from = self.p.careful_from + (self.p.neck_tilt if neck else 0.0)

    # --- the waypoints ----------------------------------------------------------------------
    def _waypoint(self, phase: str) -> np.ndarray:
        # Only the asked phase's waypoint is made (the same sums as a table of all of them, so
        # the same bits): this runs at every decision, and eleven array sums cost more than the
        # rest of the decision.
        h, p = self.home, self.p
        if phase in ("carry", "pour", "untilt"):
            # Keep the opening over the middle of the maker whatever the tilt: a person
            # watches where the stream lands and moves the container with it.
            a = math.radians(max(self._tilt, p.stream_tilt))
            return np.array([MAKER_POS[0], MAKER_POS[1] - self.lip * math.sin(a),
                             self.plate_z + self.carry_height + self.grasp_z - self._drop])
        if phase in ("reach", "close"):
            return h
        offset = {
            "approach": (0.0, -p.side_offset, 0.0),
            "lift": (0.0, 0.0, self.carry_height + p.lift_clearance),
            "return": (0.0, 0.0, p.lift_clearance),
            "lower": (0.0, 0.0, p.put_down_height),
            "release": (0.0, 0.0, p.put_down_height),
            "retreat": (0.0, -p.side_offset, 0.0),
        }[phase]
        return h + list(offset)

    _ORDER = ("approach", "reach", "close", "lift", "carry", "pour", "untilt", "return", "lower",
              "release", "retreat")

    def _next(self, t: float) -> None:
        i = self._ORDER.index(self._phase)
        if i + 1 == len(self._ORDER):
            self._done = True
            return
        self._phase = self._ORDER[i + 1]
        self._phase_t = t
        if self._phase == "carry":
            self._judge_mix()

    def _judge_mix(self) -> None:
        """After lifting: how runny does the mix look? (0 thick .. 1 runny, noisy)."""
        truth = (8 - self._viscosity) / 7
        spread = self.p.perception_noise * (1.0 - self.experience) + self.p.perception_floor
        self._judged = min(1.0, max(0.0, truth + spread * self.rng.normal()))
        self._drop = self.p.runny_drop * self._judged

    def done(self) -> bool:
        """True once the last phase (retreat) has ended."""
        return self._done

    @property
    def phase(self) -> str:
        """The current phase.

        Approach, reach, close, lift, carry, pour, untilt, return, lower, release or retreat.
        """
        return self._phase

    # --- one decision -----------------------------------------------------------------------
    def command(self, obs: Observation) -> HandCommand:
        """The next hand command: move the target towards the phase's waypoint.

        The target moves at most ``speed × update_period`` per call; a phase ends when its waypoint
        is reached (or its time or particle condition holds) and the next one begins.

        Parameters
        ----------
        obs : Observation
            The scene now (time, hand pose, particle counts).

        Returns
        -------
        HandCommand
            Target position, shape (3,), orientation (w, x, y, z) and grip in [0, 1].
        """
        dt, p = self.update_period, self.p
        t = obs.time
        if self._target is None:
            self._target = obs.hand_pos.copy()
            self._phase_t = t
        goal = self._waypoint(self._phase)
        step = goal - self._target
        # ‖v‖ as np.linalg.norm computes it (sqrt of v·v, the same bits) without its checks.
        dist = math.sqrt(step.dot(step))
        max_step = self.speed * dt
        self._target = goal.copy() if dist <= max_step else self._target + step * (max_step / dist)
        off = obs.hand_pos - goal
        arrived = dist <= max_step and math.sqrt(off.dot(off)) < p.arrive_tolerance
        in_phase = t - self._phase_t
        ph = self._phase
        if ph == "close":
            self._grip = 1.0
            if obs.holding and in_phase > p.grasp_settle:
                self._next(t)
            elif in_phase > p.grasp_timeout:  # failed; a person would try again from the side
                self._grip = 0.0
                self._phase = "approach"
                self._phase_t = t
        elif ph == "pour":
            self._pour(obs, t)
        elif ph == "untilt":
            # Wait over the maker until the last drops have left, as a person would.
            self._tilt = max(0.0, self._tilt - p.untilt_speed * dt)
            if obs.in_container != self._last_count:
                self._last_count, self._still_since = obs.in_container, t
            if self._tilt == 0.0 and (t - self._still_since > p.drip_wait
                                      or in_phase > p.untilt_timeout):
                self._next(t)
        elif ph == "release":
            self._grip = 0.0
            if in_phase > p.release_time:
                self._next(t)
        elif arrived or in_phase > p.phase_timeout:
            self._next(t)
        self._noise_step(dt)
        pos = self._target + self._noise[:3]
        holding_phase = ph not in ("approach", "reach", "retreat")
        tilt = self._tilt + (self._noise[3] if holding_phase else 0.0)
        return HandCommand(pos=pos, quat=tilt_quat(tilt), grip=self._grip)

    def _pour(self, obs: Observation, t: float) -> None:
        dt, p = self.update_period, self.p
        self._hist.append((t, obs.in_container))
        while self._hist and t - self._hist[0][0] > p.flow_window:
            self._hist.popleft()
        t0, n_then = self._hist[0]
        rate = (n_then - obs.in_container) / max(t - t0, dt)
        self._peak_rate = max(self._peak_rate, rate)
        runny = min(1.0, max(0.0, (self._peak_rate / p.desired_flow - 1.0) / p.runny_burst))
        self._drop = max(self._drop, p.runny_drop * max(runny, self._judged))
        # Pouring an amount, a person pours carefully: half the flow they would otherwise want.
        want = p.desired_flow if self.target is None else p.amount_flow * p.desired_flow
        creeping = self.target is not None and self._tilt >= self.careful_from
        if creeping and not p.hold_flow:
            # Pouring an amount, past the careful angle: creep on until it is time to stop.
            self._tilt = min(self.max_tilt, self._tilt + p.careful_speed * dt)
        elif rate < p.flow_low * want:
            speed = p.careful_speed if creeping else p.tilt_speed
            self._tilt = min(self.max_tilt, self._tilt + speed * dt)
        elif rate > p.flow_high * want:
            self._tilt = max(0.0, self._tilt - p.back_off * p.tilt_speed * dt)
        if self._onset is None and rate > 0:
            self._onset = self._tilt  # remembered: below this angle nothing flows
        if self._tilt >= self.max_tilt and self._max_tilt_t is None:
            self._max_tilt_t = t
        left = self.n0 - obs.in_container
        if self.target is None or self.target >= self.n0:
            stop = obs.in_container <= (p.leave_behind if self.target is None else 0)
        else:
            # What still comes after deciding to stop: the flow times the reaction time and
            # the time it takes to tilt back below the angle at which the flow started.
            back = max(0.0, self._tilt - (self._onset or self._tilt)) / p.untilt_speed
            stop = left + rate * (self.anticipation + back) >= self.target
        if self._max_tilt_t is not None and t - self._max_tilt_t > self.hold_time:
            stop = True
        if stop or t - self._phase_t > p.pour_timeout:
            self._next(t)

    def _noise_step(self, dt: float) -> None:
        # Ornstein–Uhlenbeck with a correlation time of noise_tau seconds. The factors are
        # those of every step for one dt (the same products, so the same bits).
        if dt != self._noise_dt:
            theta = dt / self.p.noise_tau
            self._noise_dt, self._noise_theta = dt, theta
            self._noise_gain = self._noise_scale * math.sqrt(2 * theta)
        self._noise += -self._noise_theta * self._noise + self._noise_gain * self.rng.normal(
            size=4)


def noisy_params(base: PlayerParams | None = None) -> PlayerParams:
    """A clumsier player: three times the noise, faster tilting."""
    b = base or PlayerParams()
    return replace(b, noise_pos=3 * b.noise_pos, noise_tilt=3 * b.noise_tilt,
                   tilt_speed=1.6 * b.tilt_speed)


PLAYERS = {
    "scripted": lambda kitchen, **kw: ScriptedPlayer(kitchen, **kw),
    "noisy": lambda kitchen, **kw: ScriptedPlayer(kitchen, params=noisy_params(), **kw),
}
"""Registry of simulated players by name (the CLI's ``--player``)."""
