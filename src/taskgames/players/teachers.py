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

    Parameters
    ----------
    goal : float
        Height fraction to stop at.
    lead : float
        Stop this much before the goal (liquid still in flight lands afterwards).
    s_pour : float
        Lip position (m, along the pouring direction from the cup axis) where pouring begins.
    theta_pre, theta_max : float
        Tilt reached on arrival (just before liquid runs) and the largest tilt (rad).
    """

    def __init__(self, *, goal: float = 0.8, lead: float = 0.02, s_pour: float = -0.015,
                 s_end: float = 0.03, theta_pre: float = 0.45, theta_max: float = 2.2,
                 approach_speed: float = 0.08, creep: float = 0.003, tilt_rate: float = 0.18,
                 back_rate: float = 1.2) -> None:
        if not 0.0 < goal < 1.0:
            raise ValueError(f"goal must be a height fraction in (0, 1), got {goal!r}")
        self.goal, self.lead = goal, lead
        self.s_pour, self.s_end = s_pour, s_end
        self.theta_pre, self.theta_max = theta_pre, theta_max
        self.approach_speed, self.creep = approach_speed, creep
        self.tilt_rate, self.back_rate = tilt_rate, back_rate
        self.reset()

    def reset(self) -> None:
        self.returning = False

    def velocity(self, x, rho=None) -> np.ndarray:
        s, theta = float(x[0]), float(x[1])
        height = float(np.atleast_1d(rho)[0])
        if height >= self.goal - self.lead:
            self.returning = True
        if self.returning:
            theta_dot = -self.back_rate if theta > 0.1 else _toward(theta, 0.0, 4.0, 0.4)
            s_dot = self.creep if theta > 0.1 else _toward(s, self.s_end, 2.0, 0.05)
            return np.array([s_dot, theta_dot])
        if s < self.s_pour:  # approach; pre-tilt on the way, in proportion to the distance left
            s_dot = max(_toward(s, self.s_pour, 1.5, self.approach_speed), 0.01)
            frac = 1.0 - min(max((self.s_pour - s) / 0.1, 0.0), 1.0)
            return np.array([s_dot, _toward(theta, self.theta_pre * frac, 3.0, 0.6)])
        theta_dot = self.tilt_rate if theta < self.theta_max else 0.0
        return np.array([self.creep, theta_dot])
