"""Corrective demonstrations (HG-DAgger) for pouring: the teacher takes over where it matters.

The learners here are hand-written velocity fields with the two faults the fitted ExtGMM shows
(docs/learning.md): one tilts past the teacher's pouring tilt, one holds its tilt and never tilts
back. Each is poured for real (two pours of ~150 particles, about 25 s of CPU).
"""

import numpy as np
import pytest

from taskgames.experiments import pouring
from taskgames.experiments import pouring_corrections as C
from taskgames.players.teachers import PouringTeacher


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
