"""The hand's two PID updates of one 1 kHz step, compiled (numba).

The same operations in the same order as :meth:`taskgames.sim.hand.PID.update` on Python
floats (IEEE doubles, no fused multiply-add), so the same bits; one compiled call for both
controllers costs less than the Python arithmetic of one.

A controller's state is an array ``state`` (7,): the integral (3), the last error (3) and
whether there is a last error (1.0) or not (0.0); its gains ``gain`` (5,): kp, ki, kd, limit
and the exponent 2.0 of the norm's squares. Python's ``x ** 2`` calls libm's ``pow``, which can
differ from ``x * x`` in the last bit; an exponent read at run time keeps the compiler from
turning ``pow`` into a product.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, inline="always")
def _clamp(x, cap):
    # Python's min(cap, max(-cap, x)): max keeps -cap unless x is larger, min keeps cap
    # unless the value is smaller.
    y = x if x > -cap else -cap
    return y if y < cap else cap


@numba.njit(cache=True, nogil=True)
def pid_update(e0, e1, e2, dt, state, gain, out, at):  # pragma: no cover - compiled
    """One PID update of the error (e0, e1, e2); the command goes to ``out[at:at + 3]``."""
    kp, ki, kd_, limit = gain[0], gain[1], gain[2], gain[3]
    cap = limit / ki if ki > 0 else math.inf
    i0 = state[0] = _clamp(state[0] + e0 * dt, cap)
    i1 = state[1] = _clamp(state[1] + e1 * dt, cap)
    i2 = state[2] = _clamp(state[2] + e2 * dt, cap)
    if state[6] != 0.0:
        l0, l1, l2 = state[3], state[4], state[5]
    else:
        l0, l1, l2 = e0, e1, e2
    state[3], state[4], state[5], state[6] = e0, e1, e2, 1.0
    kd = kd_ / dt
    o0 = kp * e0 + ki * i0 + kd * (e0 - l0)
    o1 = kp * e1 + ki * i1 + kd * (e1 - l1)
    o2 = kp * e2 + ki * i2 + kd * (e2 - l2)
    two = gain[4]
    n = math.sqrt(o0 ** two + o1 ** two + o2 ** two)
    if n > limit:
        f = limit / n
        o0, o1, o2 = o0 * f, o1 * f, o2 * f
    out[at] = o0
    out[at + 1] = o1
    out[at + 2] = o2


@numba.njit(cache=True, nogil=True)
def hand_pids(pos, target, rot_err, dt, lin_state, lin_gain, ang_state, ang_gain, dv,
              w):  # pragma: no cover - compiled
    """Both controllers of the hand for one step.

    Parameters
    ----------
    pos, target : ndarray, shape (3,)
        The grasp frame's position and its target.
    rot_err : ndarray, shape (3,)
        Rotation vector from the hand's orientation to the target's.
    dt : float
    lin_state, ang_state : ndarray, shape (7,)
    lin_gain, ang_gain : ndarray, shape (5,)
    dv : ndarray, shape (6,)
        The hand's velocity (a view of ``qvel``): the linear command goes to ``dv[:3]``.
    w : ndarray, shape (3,)
        Receives the angular command (world frame).
    """
    pid_update(target[0] - pos[0], target[1] - pos[1], target[2] - pos[2], dt, lin_state,
               lin_gain, dv, 0)
    pid_update(rot_err[0], rot_err[1], rot_err[2], dt, ang_state, ang_gain, w, 0)


def pid_state() -> np.ndarray:
    """A fresh controller state (no integral, no last error), shape (7,)."""
    return np.zeros(7)
