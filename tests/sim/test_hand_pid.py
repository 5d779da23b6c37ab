"""The compiled PID of the hand gives the bits of the plain Python arithmetic it replaced."""

from __future__ import annotations

import math

import numpy as np

from taskgames.sim.hand import PID


class _PythonPID:
    """The controller as it was written in Python floats before it was compiled (issue 15)."""

    def __init__(self, kp, ki, kd, limit):
        self.kp, self.ki, self.kd, self.limit = kp, ki, kd, limit
        self.i = [0.0, 0.0, 0.0]
        self.last = None

    def update(self, error, dt):
        e0, e1, e2 = float(error[0]), float(error[1]), float(error[2])
        i = self.i
        cap = self.limit / self.ki if self.ki > 0 else math.inf
        i0 = i[0] = min(cap, max(-cap, i[0] + e0 * dt))
        i1 = i[1] = min(cap, max(-cap, i[1] + e1 * dt))
        i2 = i[2] = min(cap, max(-cap, i[2] + e2 * dt))
        last = self.last or (e0, e1, e2)
        self.last = (e0, e1, e2)
        kp, ki, kd = self.kp, self.ki, self.kd / dt
        o0 = kp * e0 + ki * i0 + kd * (e0 - last[0])
        o1 = kp * e1 + ki * i1 + kd * (e1 - last[1])
        o2 = kp * e2 + ki * i2 + kd * (e2 - last[2])
        n = math.sqrt(o0 ** 2 + o1 ** 2 + o2 ** 2)
        if n > self.limit:
            f = self.limit / n
            return (o0 * f, o1 * f, o2 * f)
        return (o0, o1, o2)


def test_compiled_pid_equals_the_python_floats():
    rng = np.random.default_rng(7)
    for kp, ki, kd, limit in [(25.0, 2.0, 0.0, 1.2), (25.0, 2.0, 0.0, 8.0), (3.0, 0.0, 0.4, 0.5),
                              (1.0, 50.0, 0.01, math.inf)]:
        fast, ref = PID(kp=kp, ki=ki, kd=kd, limit=limit), _PythonPID(kp, ki, kd, limit)
        clipped = 0
        for _ in range(3000):
            e = rng.normal(scale=rng.choice([1e-4, 0.05, 3.0]), size=3)
            got, want = fast.update(e, 0.001), ref.update(e, 0.001)
            assert got == want
            clipped += math.hypot(*want) >= limit * (1 - 1e-12)
        if limit < math.inf:
            assert clipped > 0  # the limit was exercised
        fast.reset()
        assert not fast.state.any()


def test_reset_forgets_the_last_error():
    pid = PID(kp=1.0, kd=1.0)
    pid.update([1.0, 0.0, 0.0], 0.1)
    pid.reset()
    # No derivative kick after a reset: the first error is its own last one.
    assert pid.update([2.0, 0.0, 0.0], 0.1) == (2.0, 0.0, 0.0)


def test_hand_step_quaternions_are_mujocos():
    """The error rotation and the frame change equal MuJoCo's mju_* functions bit for bit."""
    import mujoco

    from taskgames.sim.hand_pid import hand_step

    rng = np.random.default_rng(5)
    gain = np.array([25.0, 0.0, 0.0, math.inf, 2.0])  # a pure P: the command is 25 x the error
    for i in range(4000):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        if i % 4 == 0:  # near the target, as in a trial
            t = q + rng.normal(scale=1e-4, size=4)
        elif i % 4 == 1:  # the target itself: zero error
            t = q.copy()
        else:
            t = rng.normal(size=4)
        t /= np.linalg.norm(t)
        qinv, dq, err = np.empty(4), np.empty(4), np.empty(3)
        mujoco.mju_negQuat(qinv, q)
        mujoco.mju_mulQuat(dq, t, qinv)
        if dq[0] < 0:
            dq = -dq
        mujoco.mju_quat2Vel(err, dq, 1.0)
        want = np.empty(3)
        mujoco.mju_rotVecQuat(want, np.array([25.0 * e for e in err]), qinv)
        dv = np.empty(6)
        hand_step(np.zeros(3), q, np.ones(3), t, 0.001, np.zeros(7), gain, np.zeros(7), gain, dv)
        assert np.array_equal(dv[3:], want), i
        assert np.array_equal(dv[:3], np.full(3, 25.0))
