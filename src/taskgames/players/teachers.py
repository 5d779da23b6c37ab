"""Scripted teachers for the robot demonstrations of the action-model paper (Sec. IV).

Each teacher is a policy with the learned models' interface, ``velocity(x, rho) -> x_dot``, so it
drives the same robot through the same execution loop as the learned models do: the
demonstrations are what the robot's sensors recorded while the teacher moved it (kinesthetic
teaching). Every teacher *reacts to the feature*, so the coupling between geometry and feature is
in the data:

- :class:`PouringTeacher` tilts the source cup and tilts back once the liquid height reaches the
  goal (80 %).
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
    """Pour until the target cup's liquid height reaches ``goal``; ξ = (s, θ), ρ = (height,).

    The lip creeps across the target cup's mouth at a steady speed (s runs from about −0.035 to
    ``s_end``) while the teacher tilts: briskly up to ``theta_pre``, on until the liquid runs,
    slowly while it runs, and back upright once the height reaches ``goal − lead``.

    Parameters
    ----------
    goal : float
        Height fraction to reach.
    lead : float
        Tilt back this much before the goal: what is in flight and what dribbles off the lip
        afterwards lands later.
    s_end : float
        Where the lip stops (m along the pouring direction from the cup axis).
    theta_pre, theta_max : float
        Tilt reached briskly (just before liquid runs) and the largest tilt (rad).
    """

    def __init__(self, *, goal: float = 0.8, lead: float = 0.28, s_end: float = 0.025,
                 theta_pre: float = 1.0, theta_max: float = 2.2, creep: float = 0.006,
                 pre_rate: float = 0.5, tilt_rate: float = 0.3, tilt_slow: float = 0.1,
                 back_rate: float = 2.5) -> None:
        if not 0.0 < goal < 1.0:
            raise ValueError(f"goal must be a height fraction in (0, 1), got {goal!r}")
        self.goal, self.lead, self.s_end = goal, lead, s_end
        self.theta_pre, self.theta_max = theta_pre, theta_max
        self.creep, self.pre_rate = creep, pre_rate
        self.tilt_rate, self.tilt_slow, self.back_rate = tilt_rate, tilt_slow, back_rate
        self.reset()

    def reset(self) -> None:
        self.returning = False

    def velocity(self, x, rho=None) -> np.ndarray:
        s, theta = float(x[0]), float(x[1])
        height = float(np.atleast_1d(rho)[0])
        s_dot = float(np.clip(2.0 * (self.s_end - s), 0.0, self.creep))
        if height >= self.goal - self.lead:
            self.returning = True
        if self.returning:
            # Fast until the stream stops, then gently: stopping a fast tilt sloshes liquid out.
            if theta > 0.9:
                theta_dot = -self.back_rate
            else:
                theta_dot = -0.5 if theta > 0.1 else _toward(theta, 0.0, 4.0, 0.4)
            return np.array([s_dot, theta_dot])
        if theta < self.theta_pre:
            rate = self.pre_rate
        else:  # tilt on until the liquid runs, then slowly so the stream stays steady
            rate = self.tilt_rate if height < 0.02 else self.tilt_slow
        return np.array([s_dot, rate if theta < self.theta_max else 0.0])
