"""Scripted teachers for the robot demonstrations of the action-model paper (Sec. IV).

Each teacher is a policy with the learned models' interface, ``velocity(x, rho) -> x_dot``, so it
drives the same robot through the same execution loop as the learned models do: the
demonstrations are what the robot's sensors recorded while the teacher moved it (kinesthetic
teaching). Every teacher *reacts to the feature*, so the coupling between geometry and feature is
in the data:

- :class:`PouringTeacher` tilts the source cup and tilts back once the liquid height plus
  what will still arrive (the stream in the air, and what the return tips over the lip)
  reaches the goal (80 %).
- :class:`HeightPouringTeacher` pours the same way but sees only what the learned models see,
  the height (and its own tilt): it tilts back once the height it started from plus the rise it
  expects if it turned back now reaches the goal.
- :class:`DrinkingTeacher` brings the cup to the lips upright and tilts only while the lips press
  on the rim.
- :class:`HandoverTeacher` brings the object to the hand and opens the gripper only once the
  person pulls on it (the wrist force rises).

Teachers keep a little state (a human remembers that they have started to tilt back); call
:meth:`reset` before each demonstration.
"""

from __future__ import annotations

import numpy as np


def _toward(value: float, goal: float, gain: float, limit: float) -> float:
    return float(np.clip(gain * (goal - value), -limit, limit))


class PouringTeacher:
    """Pour until the target cup's liquid height reaches ``goal``; ξ = (s [cm], θ [rad]),
    ρ = (height,).

    The lip creeps across the target cup's mouth at a steady speed (s from about −3.5 cm to
    ``s_end``) while the teacher tilts the cup smoothly towards ``theta_pour`` and, once the
    height plus what will still arrive reaches ``goal``, smoothly back upright.

    What will still arrive: with ``carry = (a, b, c)`` and two more features, the amount left in
    the source cup and the stream in the air (both in target-cup height fractions), it is
    ``a + b · left + c · stream`` — the stream lands, and the return itself tips more over the
    lip the more is left in the source, as a person pouring sees (docs/learning.md, issue 19);
    without ``carry``, a fixed ``lead``.

    Parameters
    ----------
    goal : float
        Height fraction to reach.
    lead : float
        Tilt back this much before the goal: what is in flight and what dribbles off the lip
        while the cup turns back lands later.
    s_end : float
        Where the lip stops (cm along the pouring direction from the cup axis).
    theta_pour : float
        Tilt to pour at (rad).
    carry : tuple of 3 floats or None
        (a, b, c) of what still arrives after the decision, ``a + b · left + c · stream``.
    """

    def __init__(self, *, goal: float = 0.8, lead: float = 0.28, s_end: float = 2.5,
                 theta_pour: float = 1.45, creep: float = 0.6, gain: float = 1.2,
                 max_rate: float = 0.6, back_rate: float = 2.5,
                 carry: tuple[float, float, float] | None = None) -> None:
        if not 0.0 < goal < 1.0:
            raise ValueError(f"goal must be a height fraction in (0, 1), got {goal!r}")
        if carry is not None and len(carry) != 3:
            raise ValueError(f"carry must be (a, b, c) of a + b * left + c * stream, got "
                             f"{carry!r}")
        self.carry = None if carry is None else tuple(float(v) for v in carry)
        self.goal, self.lead, self.s_end = goal, lead, s_end
        self.theta_pour, self.creep, self.gain = theta_pour, creep, gain
        self.max_rate, self.back_rate = max_rate, back_rate
        self.reset()

    def reset(self) -> None:
        """Start a new pour: tilting towards ``theta_pour`` again, not returning."""
        self.returning = False

    def velocity(self, x, rho=None) -> np.ndarray:
        """The teacher's velocity at state ``x`` with features ``rho``.

        Parameters
        ----------
        x : array_like, shape (2,)
            (s [cm], θ [rad]).
        rho : array_like, shape (1,) or (3,)
            (height fraction,) or (height, left in the source, stream in the air); reaching
            ``goal`` with what will still arrive (``lead``, or ``carry``) turns the cup back for
            good.

        Returns
        -------
        ndarray, shape (2,)
            (ṡ, θ̇): the creep across the mouth and the tilt rate, both clipped.
        """
        s, theta = float(x[0]), float(x[1])
        rho = np.atleast_1d(rho)
        height = float(rho[0])
        s_dot = float(np.clip(2.0 * (self.s_end - s), 0.0, self.creep))
        if self.carry is None:
            still = self.lead
        elif len(rho) < 3:
            raise ValueError("a teacher with carry needs rho = (height, left in the source, "
                             f"stream in the air), got {len(rho)} feature(s)")
        else:
            a, b, c = self.carry
            still = a + b * float(rho[1]) + c * float(rho[2])
        if height + still >= self.goal:
            self.returning = True
        goal = 0.0 if self.returning else self.theta_pour
        theta_dot = float(np.clip(self.gain * (goal - theta), -self.back_rate, self.max_rate))
        return np.array([s_dot, theta_dot])



class HeightPouringTeacher(PouringTeacher):
    """Pour until the target cup's height reaches ``goal``, seeing only ρ = (height,) and ξ.

    The learned models see the height only, so a teacher that needs the source cup or the
    stream (``PouringTeacher(carry=...)``) shows a stopping rule they cannot imitate, and the
    fixed-height teacher (``lead``) overfills from fuller cups (docs/learning.md, issue 19).
    This one decides from what a person watching the target cup alone can tell:

    * **The source pours the same whatever is in the target**, so what ends up in the target
      *after the start* depends on how much has been poured when the cup turns back, not on
      the starting height ``h_start`` (the height it saw at the start of the pour, remembered).
      Calibrated: the rise from the start is the same from 0, 20, 30 and 50 % (training
      settings, /tmp/h19b/calib.jsonl of issue 19).
    * **What still lands after the decision** is the stream in flight plus what the return tips
      over the lip. While the source is still full enough to stand at the lip this is about
      constant (``after``); once more than ``p_full`` has been poured, less is left above the
      lip and it shrinks by ``shrink`` per unit poured (the source's content is the bottle's
      minus what was poured, mass conservation). So ``still = after − shrink ·
      max(0, poured − p_full)`` with poured = height − ``h_start``.
    * **Before the stream arrives** (the height has not risen by ``min_rise``), turning back
      still tips liquid out: about ``pre`` while nothing has passed the lip (up to
      ``pre_theta``), and more the further the cup tilts past it, as the stream has left the
      lip and is in flight: ``still = min(after, pre + pre_slope · max(0, θ − pre_theta))``.
      This is what lets a nearly full cup (start above ~45 %) stop short of overfilling, where
      even one moment of stream landing would be too much. Calibrated by tilting back at a
      fixed tilt (1.0, 1.05, 1.1, 1.15 rad from 40 and 50 %: 0.247, 0.255, 0.266, 0.308
      arrive).

    The cup tilts back for good once ``height + still ≥ goal``. With the calibrated defaults the
    stopping height is about 0.52 from an empty cup (the fixed-height teacher's 0.52) and 0.45
    from 20–45 %: the lead grows with the starting height, because from a fuller cup less has
    been poured and more is left to tip out. The same creep, tilt and rates as
    :class:`PouringTeacher`.

    Parameters
    ----------
    after, shrink, p_full : float
        What still arrives after a decision once the stream runs (height fractions), and how
        it shrinks with what was poured beyond ``p_full``.
    min_rise : float
        Rise above ``h_start`` that means the stream has arrived (one particle is 0.0075).
    pre, pre_slope, pre_theta : float
        What the return tips out before the stream arrives, at tilt ``pre_theta`` (rad), and
        its growth per rad of tilt.
    tilt_cap : bool
        Also cap what still lands by that tilt rule once the stream runs (default off: the
        calibrated teacher of docs/learning.md).
    **kwargs
        ``goal``, ``s_end``, ``theta_pour`` and the rates of :class:`PouringTeacher`.
    """

    def __init__(self, *, after: float = 0.3485, shrink: float = 0.2516, p_full: float = 0.25,
                 min_rise: float = 0.005, pre: float = 0.25, pre_slope: float = 0.8,
                 pre_theta: float = 1.1, tilt_cap: bool = False, **kwargs) -> None:
        if "carry" in kwargs or "lead" in kwargs:
            raise ValueError("HeightPouringTeacher has its own rule; no carry or lead")
        super().__init__(**kwargs)
        self.tilt_cap = tilt_cap
        self.after, self.shrink, self.p_full = after, shrink, p_full
        self.min_rise, self.pre = min_rise, pre
        self.pre_slope, self.pre_theta = pre_slope, pre_theta

    def reset(self) -> None:
        """Start a new pour: the next height seen is the start's."""
        super().reset()
        self.h_start: float | None = None

    def still(self, height: float, theta: float) -> float:
        """What would still land if the cup turned back now (height fraction)."""
        if self.h_start is None:
            self.h_start = height
        return float(self.still_after(height - self.h_start, theta))

    def still_after(self, poured, theta):
        """:meth:`still` from what has been poured since the start and the tilt, without the
        remembered start; scalars or arrays of one shape (the learner's ``forecast`` feature,
        ``experiments.pouring.learner_rho``, is ``height + still_after(rise, θ)``).
        """
        poured, theta = np.asarray(poured, dtype=float), np.asarray(theta, dtype=float)
        # Never more than with the stream running (past ~1.2 rad it always has arrived).
        before = np.minimum(self.after,
                            self.pre + self.pre_slope * np.maximum(0.0, theta - self.pre_theta))
        running = self.after - self.shrink * np.maximum(0.0, poured - self.p_full)
        if self.tilt_cap:
            # A return from a low tilt tips out less, stream or not: a slower tilt than the
            # calibration's lets the stream land below ~1.22 rad, where `after` is too much.
            running = np.minimum(running, before)
        return np.where(poured < self.min_rise, before, running)

    def velocity(self, x, rho=None) -> np.ndarray:
        """The teacher's velocity at state ``x``; only ``rho[0]`` (the height) is used.

        Parameters
        ----------
        x : array_like, shape (2,)
            (s [cm], θ [rad]).
        rho : array_like, shape (1,) or more
            (height fraction, ...); the rest (the full view) is ignored.

        Returns
        -------
        ndarray, shape (2,)
            (ṡ, θ̇), clipped as :class:`PouringTeacher`'s.
        """
        s, theta = float(x[0]), float(x[1])
        height = float(np.atleast_1d(rho)[0])
        if height + self.still(height, theta) >= self.goal:
            self.returning = True
        s_dot = float(np.clip(2.0 * (self.s_end - s), 0.0, self.creep))
        goal = 0.0 if self.returning else self.theta_pour
        theta_dot = float(np.clip(self.gain * (goal - theta), -self.back_rate, self.max_rate))
        return np.array([s_dot, theta_dot])

class DrinkingTeacher:
    """Bring the cup's rim to the lips upright, tilt only while the lips press on the rim.

    ξ = (x, y, z, θ): the rim point in the nose frame (m) and the cup's tilt towards the face
    (rad); ρ = (rim force [N],).

    Parameters
    ----------
    goal : array of 3
        Rim point at the end, in the nose frame (a few mm into the soft lips).
    contact : float
        Rim force (N) that means the lips touch.
    theta_drink : float
        Tilt to drink at (rad).
    """

    def __init__(self, *, goal=(-0.006, 0.0, -0.044), contact: float = 1.0,
                 release: float = 0.3, theta_drink: float = 0.8, tilt_rate: float = 0.4,
                 speed: float = 0.1, gain: float = 3.0) -> None:
        self.goal = np.asarray(goal, dtype=float)
        if self.goal.shape != (3,):
            raise ValueError(f"goal must be a point (x, y, z) in the nose frame, got {goal!r}")
        self.contact, self.release = contact, release
        self.theta_drink, self.tilt_rate = theta_drink, tilt_rate
        self.speed, self.gain = speed, gain

    def reset(self) -> None:
        """Stateless; present for a uniform teacher interface."""

    def velocity(self, x, rho=None) -> np.ndarray:
        """The teacher's velocity at state ``x`` with features ``rho``.

        Parameters
        ----------
        x : array_like, shape (4,)
            (x, y, z, θ): rim point in the nose frame (m) and tilt (rad).
        rho : array_like, shape (1,)
            (rim force [N],). Tilting happens only while it is at least ``contact``.

        Returns
        -------
        ndarray, shape (4,)
            The rim's velocity towards ``goal`` (at most ``speed``) and the tilt rate.
        """
        x = np.asarray(x, dtype=float)
        force = float(np.atleast_1d(rho)[0])
        v = self.gain * (self.goal - x[:3])
        n = np.linalg.norm(v)
        if n > self.speed:
            v *= self.speed / n
        theta = x[3]
        if force >= self.contact:
            theta_dot = self.tilt_rate if theta < self.theta_drink else 0.0
        elif force < self.release and theta > 0.0:
            theta_dot = -min(self.tilt_rate, 3.0 * theta)
        else:
            theta_dot = 0.0
        return np.concatenate([v, [theta_dot]])


class HandoverTeacher:
    """Bring the object to the hand; open the gripper only as the person pulls on it.

    ξ = (x, y, z, o): the TCP relative to the person's grip point (m) and the gripper's opening
    set-point relative to the grasp (m); ρ = (wrist force norm relative to its first reading [N],).
    Near the hand the teacher opens at a rate proportional to the pull (``open_gain`` m/s per N
    above ``pull``) and, once the gripper has started to give, all the way; a bump on the way
    (farther than ``near``) never opens it.

    Parameters
    ----------
    pull : float
        Force rise (N) below which nothing happens.
    near : float
        Only a pull within this distance of the hand counts (m).
    open_by : float
        How far to open (m).
    """

    def __init__(self, *, pull: float = 1.0, near: float = 0.03, open_by: float = 0.05,
                 open_gain: float = 0.01, open_rate: float = 0.06, speed: float = 0.5,
                 gain: float = 1.2) -> None:
        self.pull, self.near, self.open_by = pull, near, open_by
        self.open_gain, self.open_rate = open_gain, open_rate
        self.speed, self.gain = speed, gain
        self.reset()

    def reset(self) -> None:
        """Stateless; present for a uniform teacher interface."""

    def velocity(self, x, rho=None) -> np.ndarray:
        """The teacher's velocity at state ``x`` with features ``rho``.

        Parameters
        ----------
        x : array_like, shape (4,)
            (x, y, z, o): TCP relative to the grip point (m) and gripper opening set-point (m).
        rho : array_like, shape (1,)
            (wrist force norm relative to its first reading [N],).

        Returns
        -------
        ndarray, shape (4,)
            The TCP's velocity towards the grip point (at most ``speed``) and the opening rate.
        """
        x = np.asarray(x, dtype=float)
        force = float(np.atleast_1d(rho)[0])
        v = -self.gain * x[:3]
        n = np.linalg.norm(v)
        if n > self.speed:
            v *= self.speed / n
        o_dot = 0.0
        if x[3] >= self.open_by:
            o_dot = 0.0
        elif x[3] > 0.012:  # the grip has given: let go completely
            o_dot = self.open_rate
        elif np.linalg.norm(x[:3]) < self.near:
            o_dot = float(np.clip(self.open_gain * (force - self.pull), 0.0, self.open_rate))
        return np.concatenate([v, [o_dot]])
