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
def hand_step(pos, quat, target, target_quat, dt, lin_state, lin_gain, ang_state, ang_gain,
              dv):  # pragma: no cover - compiled
    """The hand's controller for one step: the pose error, both PIDs, the hand's velocity.

    The quaternion steps are those of MuJoCo's ``mju_negQuat``, ``mju_mulQuat`` (in the order
    of its AVX build, the installed wheel's), ``mju_quat2Vel`` and ``mju_rotVecQuat``, which
    the Python controller called; tests/sim/test_hand_pid.py checks them against MuJoCo.

    Parameters
    ----------
    pos, quat : ndarray, shape (3,) and (4,)
        The grasp frame's pose (views of ``qpos``).
    target, target_quat : ndarray, shape (3,) and (4,)
        Its target.
    dt : float
    lin_state, ang_state : ndarray, shape (7,)
    lin_gain, ang_gain : ndarray, shape (5,)
    dv : ndarray, shape (6,)
        The hand's velocity (a view of ``qvel``): linear (world frame) then angular (body
        frame, as a free joint has it).
    """
    # Conjugate of the hand's orientation, and dq = target * conj(q) (the error rotation).
    c0, c1, c2, c3 = quat[0], -quat[1], -quat[2], -quat[3]
    t0, t1, t2, t3 = target_quat[0], target_quat[1], target_quat[2], target_quat[3]
    d0 = (t0 * c0 - t1 * c1) + (-t2 * c2 - t3 * c3)
    d1 = (t0 * c1 + t1 * c0) + (t2 * c3 - t3 * c2)
    d2 = (t0 * c2 - t1 * c3) + (t2 * c0 + t3 * c1)
    d3 = (t0 * c3 + t1 * c2) + (-t2 * c1 + t3 * c0)
    if d0 < 0:
        d0, d1, d2, d3 = -d0, -d1, -d2, -d3
    # mju_quat2Vel(dq, 1): the rotation vector.
    norm = math.sqrt(d1 * d1 + d2 * d2 + d3 * d3)
    if norm < 1e-15:
        a0, a1, a2 = 1.0, 0.0, 0.0
    else:
        inv = 1 / norm
        a0, a1, a2 = d1 * inv, d2 * inv, d3 * inv
    speed = 2 * math.atan2(norm, d0)
    if speed > math.pi:
        speed -= 2 * math.pi
    speed /= 1.0
    pid_update(target[0] - pos[0], target[1] - pos[1], target[2] - pos[2], dt, lin_state,
               lin_gain, dv, 0)
    w = np.empty(3)
    pid_update(a0 * speed, a1 * speed, a2 * speed, dt, ang_state, ang_gain, w, 0)
    # mju_rotVecQuat(w, conj(q)): into the body frame.
    v0, v1, v2 = w[0], w[1], w[2]
    if v0 == 0 and v1 == 0 and v2 == 0:
        dv[3], dv[4], dv[5] = 0.0, 0.0, 0.0
    elif c0 == 1 and c1 == 0 and c2 == 0 and c3 == 0:
        dv[3], dv[4], dv[5] = v0, v1, v2
    else:
        u0 = c0 * v0 + c2 * v2 - c3 * v1
        u1 = c0 * v1 + c3 * v0 - c1 * v2
        u2 = c0 * v2 + c1 * v1 - c2 * v0
        dv[3] = v0 + 2 * (c2 * u2 - c3 * u1)
        dv[4] = v1 + 2 * (c3 * u0 - c1 * u2)
        dv[5] = v2 + 2 * (c1 * u1 - c2 * u0)


# The layout of the hand's control buffer (float64): the target pose, both controllers' states
# and gains, and the two finger actuators' controls, in one array so that a physics step passes
# one object instead of ten (after mj_step each object the call touches is a cache miss).
TARGET, TARGET_QUAT, LIN_STATE, LIN_GAIN, ANG_STATE, ANG_GAIN, FINGERS = (
    slice(0, 3), slice(3, 7), slice(7, 14), slice(14, 19), slice(19, 26), slice(26, 31),
    slice(31, 33))
BUFFER_SIZE = 33


@numba.njit(cache=True, nogil=True)
def hand_control(qpos, qvel, ctrl, buf, at, dt):  # pragma: no cover - compiled
    """:func:`hand_step` on the hand's slices of ``qpos``/``qvel``, then the fingers' controls.

    ``buf`` (``BUFFER_SIZE``,) holds the target, the states and gains (layout above) and the
    two finger controls; ``at`` (int64, (4,)) the hand's qpos and qvel addresses and the two
    finger actuators' ids.
    """
    q, v = at[0], at[1]
    # The slices of the layout above, written out (tests/sim/test_hand_pid.py checks they agree).
    hand_step(qpos[q:q + 3], qpos[q + 3:q + 7], buf[0:3], buf[3:7], dt, buf[7:14], buf[14:19],
              buf[19:26], buf[26:31], qvel[v:v + 6])
    ctrl[at[2]] = buf[31]
    ctrl[at[3]] = buf[32]


def pid_state() -> np.ndarray:
    """A fresh controller state (no integral, no last error), shape (7,)."""
    return np.zeros(7)
