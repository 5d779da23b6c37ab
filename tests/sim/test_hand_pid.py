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


def test_hand_control_is_hand_step_on_the_hands_slices():
    """The packed call (one buffer, MjData's arrays) writes what hand_step and the Python
    finger controls wrote, and leaves every other value of qpos, qvel and ctrl alone."""
    from taskgames.sim import hand_pid

    rng = np.random.default_rng(3)
    gl = np.array([25.0, 2.0, 0.0, 1.2, 2.0])
    ga = np.array([25.0, 2.0, 0.0, 8.0, 2.0])
    at = np.array([4, 2, 1, 3], np.int64)
    qpos, qvel, ctrl = rng.normal(size=14), rng.normal(size=10), rng.normal(size=5)
    buf = np.zeros(hand_pid.BUFFER_SIZE)
    ls, as_ = np.zeros(7), np.zeros(7)
    dv = qvel[2:8].copy()
    for _ in range(200):
        t, tq = rng.normal(size=3), rng.normal(size=4)
        tq /= np.linalg.norm(tq)
        qpos[7:11] /= np.linalg.norm(qpos[7:11])
        buf[hand_pid.TARGET], buf[hand_pid.TARGET_QUAT] = t, tq
        buf[hand_pid.LIN_GAIN], buf[hand_pid.ANG_GAIN] = gl, ga
        buf[hand_pid.FINGERS] = rng.uniform(0, 0.06, size=2)
        before_q, before_v, before_c = qpos.copy(), qvel.copy(), ctrl.copy()
        hand_pid.hand_step(qpos[4:7], qpos[7:11], t, tq, 0.001, ls, gl, as_, ga, dv)
        hand_pid.hand_control(qpos, qvel, ctrl, buf, at, 0.001)
        assert np.array_equal(qvel[2:8], dv)
        assert np.array_equal(buf[hand_pid.LIN_STATE], ls)
        assert np.array_equal(buf[hand_pid.ANG_STATE], as_)
        assert ctrl[1] == buf[31] and ctrl[3] == buf[32]
        assert np.array_equal(np.delete(ctrl, [1, 3]), np.delete(before_c, [1, 3]))
        assert np.array_equal(np.delete(qvel, range(2, 8)), np.delete(before_v, range(2, 8)))
        assert np.array_equal(qpos, before_q)  # the controller only reads the pose
        qpos[4:11] += rng.normal(scale=1e-3, size=7)  # the hand moved
