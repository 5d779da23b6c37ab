"""The iiwa-14 arm entity: kinematics, names, servos, gripper, wrist force sensor."""

import mujoco
import numpy as np
import pytest

from taskgames.sim.arm import IIWA14_LIMITS, READY_POSE, Arm
from taskgames.sim.physics import configure


def _build(**kw):
    spec = mujoco.MjSpec()
    configure(spec, timestep=0.002)
    Arm(**kw).add_to(spec, pos=[0.1, 0.2, 0.3])
    model = spec.compile()
    data = mujoco.MjData(model)
    return model, data, Arm(**kw).bind(model, data)


def test_stretched_arm_is_iiwa14_height_above_base():
    model, data, arm = _build()
    arm.set_configuration(np.zeros(7))
    flange = data.site_xpos[model.site("iiwa/flange").id]
    np.testing.assert_allclose(flange, [0.1, 0.2, 0.3 + 1.306], atol=1e-9)


def test_elements_are_named_and_limits_match_iiwa():
    model, _, arm = _build(name="left")
    for name in Arm(name="left").joint_names:
        assert model.joint(name).id >= 0
    np.testing.assert_allclose(arm.upper, IIWA14_LIMITS)
    np.testing.assert_allclose(np.degrees(arm.upper), [170, 120, 170, 120, 170, 120, 175])


def test_servos_hold_pose_and_follow_targets():
    model, data, arm = _build()
    arm.set_configuration(READY_POSE)
    p0, _ = arm.ee_pose()
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert np.linalg.norm(arm.ee_pose()[0] - p0) < 1e-3
    arm.command_velocity(np.full(7, 0.2), 1.0)
    for _ in range(1000):
        mujoco.mj_step(model, data)
    np.testing.assert_allclose(arm.q, READY_POSE + 0.2, atol=0.01)


def test_targets_are_clipped_to_joint_limits():
    model, data, arm = _build()
    arm.set_configuration(READY_POSE)
    arm.command_velocity(np.full(7, 100.0), 1.0)
    assert np.all(arm.target <= arm.upper + 1e-12)


def test_jacobian_predicts_tcp_motion():
    model, data, arm = _build()
    arm.set_configuration(READY_POSE)
    p0, _ = arm.ee_pose()
    J = arm.jacobian()
    dq = np.full(7, 1e-4)
    arm.set_configuration(READY_POSE + dq)
    np.testing.assert_allclose(arm.ee_pose()[0] - p0, J[:3] @ dq, atol=1e-7)


def test_gripper_opens_closes_and_wrist_force_sees_weight():
    model, data, arm = _build()
    arm.set_configuration(np.zeros(7), opening=0.02)
    arm.command_opening(0.09)
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert arm.opening() == pytest.approx(0.09, abs=0.002)
    # Stretched upward the flange z is the world z: the flange holds the gripper up (+z).
    assert arm.wrist_force()[2] == pytest.approx(0.7 * 9.81, rel=0.05)


def test_bad_configuration_is_rejected_with_the_limits():
    _, _, arm = _build()
    with pytest.raises(ValueError, match="outside the joint limits"):
        arm.set_configuration(np.full(7, 3.1))
    with pytest.raises(ValueError, match="shape"):
        arm.set_configuration(np.zeros(6))
