"""Corrective demonstrations (HG-DAgger) for pouring: the teacher takes over where it matters.

The learners here are hand-written velocity fields with the two faults the fitted ExtGMM shows
(docs/learning.md): one tilts past the teacher's pouring tilt, one holds its tilt and never tilts
back. Each is poured for real (two pours of ~150 particles, about 25 s of CPU).
"""

import numpy as np
import pytest

from taskgames.experiments import pouring
from taskgames.experiments import pouring_corrections as C
from taskgames.players.teachers import HeightPouringTeacher, PouringTeacher


class _Tilter:
    """Creep like the teacher and tilt towards ``theta`` for good (a learner that never stops)."""

    def __init__(self, theta: float) -> None:
        self.theta = theta

    def velocity(self, x, rho=None):
        assert np.atleast_1d(rho).shape == (1,)  # the learner sees the height only
        return np.array([float(np.clip(2.0 * (2.5 - x[0]), 0.0, 0.6)),
                         float(np.clip(1.2 * (self.theta - x[1]), -2.5, 0.6))])


def test_gate_takes_over_only_where_it_matters():
    teacher = PouringTeacher(goal=0.8)
    gate = C.TakeoverPolicy(_Tilter(1.4), teacher)
    x = np.array([0.0, 1.2])
    # Same as the teacher would (tilt on, low liquid): the learner drives.
    v = gate.velocity(x, np.array([0.3, 0.9, 0.0]))
    assert gate.takeover is None and v[1] == pytest.approx(0.24)
    # The learner tilts back at a low level while the teacher would pour on: takeover.
    early = C.TakeoverPolicy(_Tilter(0.0), PouringTeacher(goal=0.8))
    early.velocity(x, np.array([0.3, 0.9, 0.0]))
    assert early.takeover == 0 and early.reason.startswith("early")
    # The level passes the teacher's stopping height: the teacher latches and turns back.
    v = gate.velocity(x, np.array([0.6, 0.3, 0.0]))
    assert gate.takeover == 1 and gate.reason.startswith("late") and v[1] < 0
    # From then on the teacher drives, even where the learner would agree again.
    assert gate.velocity(np.array([0.0, 0.1]), np.array([0.3, 0.0, 0.0]))[1] < 0


@pytest.mark.parametrize(("theta", "reason"), [(1.6, "over"), (1.4, "late")])
def test_takeover_in_a_real_pour_yields_a_corrective_demo(theta, reason):
    demo, info = C.corrective_rollout(_Tilter(theta), source=140, initial=0.0, seed=3,
                                      duration=9.0)
    assert info["reason"].startswith(reason), info
    assert demo is not None and demo.R.shape == (len(demo.t), 1) and demo.X.shape[1] == 2
    # The demo starts at the takeover (the learner's own part is not in it) ...
    assert demo.t[0] == pytest.approx(info["t_takeover"], abs=0.05)
    assert demo.R[0, 0] == pytest.approx(info["height"], abs=0.02)
    # ... and shows the teacher's way out: upright again at the end, never tilting further
    # than the learner, and the cup filled without overflow (71-81 % here, seed 3).
    assert abs(demo.X[-1, 1]) < 0.1 and demo.X[:, 1].max() < theta + 0.05
    assert 0.65 < info["final"] < pouring.GOAL + 0.1, info


def _stop_height(teacher: HeightPouringTeacher, h_start: float, theta: float = 1.4) -> float:
    """The first height (rising from ``h_start`` in 0.0075 steps, one particle) at which the
    teacher turns back, at tilt ``theta``."""
    teacher.reset()
    h = h_start
    while True:
        teacher.velocity(np.array([0.0, theta]), np.array([h]))
        if teacher.returning:
            return h
        h += 0.0075


def test_height_teacher_leads_more_from_a_fuller_cup():
    t = HeightPouringTeacher(goal=0.8)
    # From an empty cup it stops where the fixed-height teacher does (0.52) ...
    assert _stop_height(t, 0.0) == pytest.approx(0.52, abs=0.0075)
    # ... from 20-40 % earlier (0.45): less poured, more left to tip out by the return.
    for h0 in (0.2, 0.3, 0.4):
        assert _stop_height(t, h0) == pytest.approx(0.4515, abs=0.0075)
    assert _stop_height(t, 0.1) > _stop_height(t, 0.3)
    # The lead (goal - stopping height) grows with the starting height.
    leads = [0.8 - _stop_height(t, h0) for h0 in (0.0, 0.1, 0.2)]
    assert leads == sorted(leads) and leads[-1] - leads[0] > 0.05


def test_height_teacher_sees_only_the_height_and_its_tilt():
    t = HeightPouringTeacher(goal=0.8)
    # Before the stream has arrived (no rise): from an empty cup tilting on ...
    t.velocity(np.array([-3.0, 0.0]), np.array([0.0]))
    assert t.velocity(np.array([0.0, 1.3]), np.array([0.0]))[1] > 0 and not t.returning
    # ... from a nearly full cup (50 %) it turns back before the stream lands, at the tilt
    # where what the return alone tips out reaches the goal (1.1 + 0.05 / 0.8 = 1.16 rad).
    t.reset()
    t.velocity(np.array([-3.0, 0.0]), np.array([0.5]))
    t.velocity(np.array([0.0, 1.15]), np.array([0.5]))
    assert not t.returning
    assert t.velocity(np.array([0.0, 1.17]), np.array([0.5]))[1] < 0 and t.returning
    # The full view's extra features (left in the source, stream) change nothing.
    a, b = HeightPouringTeacher(goal=0.8), HeightPouringTeacher(goal=0.8)
    for h in np.arange(0.0, 0.6, 0.0075):
        va = a.velocity(np.array([0.0, 1.4]), np.array([h]))
        vb = b.velocity(np.array([0.0, 1.4]), np.array([h, 5.0, 5.0]))
        assert np.array_equal(va, vb)
    # A gate probes it with more height on a copy, which leaves the teacher untouched.
    gate = C.TakeoverPolicy(_Tilter(1.4), HeightPouringTeacher(goal=0.8))
    gate.velocity(np.array([0.0, 1.2]), np.array([0.0, 1.0, 0.0]))
    assert gate.takeover is None and gate.teacher.h_start == 0.0
    with pytest.raises(ValueError, match="own rule"):
        HeightPouringTeacher(carry=(0.1, 0.2, 0.3))


class _Recorder(_Tilter):
    """A :class:`_Tilter` that keeps what it was shown."""

    def __init__(self, theta: float, width: int = 1) -> None:
        super().__init__(theta)
        self.width, self.seen = width, []

    def velocity(self, x, rho=None):
        rho = np.atleast_1d(rho)
        assert rho.shape == (self.width,)  # the learner's features only, never the full view
        self.seen.append(rho.copy())
        return super().velocity(x, rho[:1])


def test_learner_features_rise_from_the_pours_first_height():
    h = np.array([0.3, 0.3, 0.45, 0.6])
    assert pouring.learner_rho(h, 0.3, "height").shape == (4, 1)
    assert np.allclose(pouring.learner_rho(h, 0.3, "rise")[:, 0], [0.0, 0.0, 0.15, 0.3])
    both = pouring.learner_rho(0.6, 0.3, "height_rise")
    assert both.shape == (2,) and np.allclose(both, [0.6, 0.3])
    with pytest.raises(ValueError, match="rho"):
        pouring.learner_rho(h, 0.3, "left")
    # The gate shows the learner the rise from the first height it saw, not the height.
    for mode, width in (("rise", 1), ("height_rise", 2)):
        learner = _Recorder(1.4, width)
        gate = C.TakeoverPolicy(learner, HeightPouringTeacher(goal=0.8), rho_mode=mode)
        for height in (0.3, 0.35, 0.4):
            gate.velocity(np.array([0.0, 1.2]), np.array([height, 1.0, 0.0]))
        assert np.allclose([r[-1] for r in learner.seen], [0.0, 0.05, 0.1])
    # Demos recorded with the height are relabelled with the rise from their own start.
    d = C.Demo(t=np.arange(4.0), X=np.zeros((4, 2)), R=h[:, None], X_dot=np.zeros((4, 2)))
    (r,) = C.relabel([d], "rise")
    assert np.allclose(r.R[:, 0], h - 0.3) and r.X is d.X


def test_forecast_is_the_height_the_teachers_rule_stops_at():
    # The forecast is height + what the height-only teacher's rule says still lands, so every
    # one of its pours turns back when the forecast reaches the goal, from any start.
    t = HeightPouringTeacher(goal=0.8)
    h, theta = np.array([0.0, 0.0, 0.3, 0.52]), np.array([0.5, 1.3, 1.45, 1.45])
    f = pouring.learner_rho(h, 0.0, "forecast", theta=theta)[:, 0]
    assert np.allclose(f, h + t.still_after(h, theta))
    assert f[0] == pytest.approx(0.25) and f[1] == pytest.approx(0.3485)  # before the stream
    assert f[3] == pytest.approx(0.52 + 0.3485 - 0.2516 * 0.27)
    both = pouring.learner_rho(0.42, 0.4, "height_forecast", theta=1.3)
    assert both.shape == (2,) and both[0] == 0.42 and both[1] == pytest.approx(0.42 + 0.3485)
    with pytest.raises(ValueError, match="theta"):
        pouring.learner_rho(h, 0.0, "forecast")
    # forecast_tilt also caps what still lands by the tilt once the stream runs: less after a
    # return from a low tilt, the same from full tilt and before the stream.
    h2, th2 = np.array([0.0, 0.45, 0.45, 0.6]), np.array([1.0, 1.15, 1.45, 1.15])
    plain = pouring.learner_rho(h2, 0.4, "forecast", theta=th2)[:, 0]
    capped = pouring.learner_rho(h2, 0.4, "forecast_tilt", theta=th2)[:, 0]
    assert np.allclose(capped[[0, 2]], plain[[0, 2]]) and capped[1] == pytest.approx(0.45 + 0.29)
    assert np.all(capped <= plain + 1e-12) and capped[3] < plain[3]
    for h0, n in ((0.0, 150), (0.4, 150)):
        teacher = HeightPouringTeacher(goal=0.8)
        r = pouring.run_pour(teacher, initial=h0, source_particles=n, duration=6.0,
                             teacher_view=True)
        f = pouring.learner_rho(r.height, r.height[0], "forecast", theta=r.theta)[:, 0]
        j, top = int(np.argmax(f >= 0.8)), int(np.argmax(r.theta))  # decision, largest tilt
        assert f[j] >= 0.8 and r.theta[j] > 1.0, (h0, j, f[j], r.theta[j])
        # The arm turns back within a moment of the forecast reaching the goal, and only then.
        assert 0.0 <= r.t[top] - r.t[j] < 0.3 and r.theta[-1] < 0.5, (h0, r.t[top] - r.t[j])
    # The robot's pour logs the forecast and keeps the height in its result.
    learner = _Recorder(1.4)
    r = pouring.run_pour(learner, initial=0.3, source_particles=60, duration=1.0,
                         rho="forecast")
    assert r.height[0] == pytest.approx(0.3, abs=0.01) and len(r.height) == len(r.t)
    assert learner.seen[0][0] == pytest.approx(r.height[0] + 0.25, abs=1e-9)


def test_rise_is_measured_alike_in_a_robot_pour_and_a_correction():
    # The robot's own pour from 30 %: its first feature is 0 (the rise), the result keeps
    # the height.
    learner = _Recorder(1.4)
    r = pouring.run_pour(learner, initial=0.3, source_particles=60, duration=1.0, rho="rise")
    assert learner.seen[0][0] == 0.0 and r.height[0] == pytest.approx(0.3, abs=0.01)
    assert np.allclose(r.height - r.height[0], [s[0] for s in learner.seen])
    # A correction from 30 %: the teacher's part starts with the rise at the takeover (the
    # height there minus the pour's first height), not at 0.
    demo, info = C.corrective_rollout(_Recorder(1.4), source=160, initial=0.3, seed=5,
                                      duration=8.0, rho="rise",
                                      teacher=lambda: HeightPouringTeacher(goal=0.8))
    assert demo is not None and demo.R.shape == (len(demo.t), 1), info
    assert demo.R[0, 0] == pytest.approx(info["height"] - 0.3, abs=0.02) and demo.R[0, 0] > 0.1
