"""Damped least-squares task-space controller on the simulated iiwa."""

import mujoco
import numpy as np
import pytest

from taskgames.control.taskspace import TaskSpaceController, orientation_error
from taskgames.sim.arm import standalone_arm


@pytest.fixture()
def rig():
    model, data, arm = standalone_arm()
    return model, data, arm, TaskSpaceController(arm)


def test_commanded_twist_moves_tcp_along_it(rig):
    model, data, arm, ctl = rig
    p0, R0 = arm.ee_pose()
    v = np.array([0.0, 0.05, 0.03, 0, 0, 0])
    for _ in range(500):  # 1 s
        ctl.step(v, 0.002)
        mujoco.mj_step(model, data)
    p1, R1 = arm.ee_pose()
    np.testing.assert_allclose(p1 - p0, v[:3] * 1.0, atol=0.01)
    assert np.linalg.norm(orientation_error(R1, R0)) < 0.02


def test_pose_error_shrinks_under_proportional_twist(rig):
    model, data, arm, ctl = rig
    p0, R0 = arm.ee_pose()
    target = p0 + [0.1, -0.15, 0.1]
    errors = []
    for _ in range(1500):
        p, R = arm.ee_pose()
        errors.append(np.linalg.norm(target - p))
        ctl.step(ctl.pose_twist(p, R, target, R0), 0.002)
        mujoco.mj_step(model, data)
    assert errors[-1] < 0.005
    assert np.all(np.diff(errors[::50]) <= 1e-4)


def test_joint_limits_respected_when_pushed_beyond_reach(rig):
    model, data, arm, ctl = rig
    for _ in range(2000):  # 4 s straight up and out: the arm stretches to its limits
        ctl.step(np.array([0.3, 0.0, 0.3, 0.5, 0.0, 0.0]), 0.002)
        mujoco.mj_step(model, data)
        assert np.all(arm.target >= arm.lower + ctl.limit_margin - 1e-9)
        assert np.all(arm.target <= arm.upper - ctl.limit_margin + 1e-9)
    assert np.all(np.abs(arm.q) <= arm.upper + 0.02)


def test_bad_twist_shape_is_rejected(rig):
    *_, ctl = rig
    with pytest.raises(ValueError, match="shape"):
        ctl.joint_velocities(np.zeros(3))
