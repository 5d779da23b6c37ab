"""The online execution loop drives the arm with a velocity field and logs what it saw."""

import numpy as np
import pytest

from taskgames.control.loop import Task, execute
from taskgames.control.taskspace import TaskSpaceController, orientation_error
from taskgames.learn.ds import GeoGMM
from taskgames.sim.arm import standalone_arm


class LinearField:
    """ξ̇ = −2 ξ: a stable linear system with its attractor at the origin."""

    def velocity(self, x, rho=None):
        return -2.0 * np.asarray(x)


class TcpTask(Task):
    """ξ = TCP position relative to a goal; orientation held."""

    def __init__(self, arm, goal):
        self.arm, self.goal = arm, np.asarray(goal)
        self.R0 = arm.ee_pose()[1]

    def observe(self, t):
        return self.arm.ee_pose()[0] - self.goal

    def apply(self, xi, xi_dot, controller, dt):
        _, R = self.arm.ee_pose()
        controller.step(np.concatenate([xi_dot, 3.0 * orientation_error(R, self.R0)]), dt)


@pytest.fixture()
def rig():
    model, data, arm = standalone_arm()
    return model, data, arm


def test_loop_converges_to_the_attractor_of_an_analytic_field(rig):
    model, data, arm = rig
    goal = arm.ee_pose()[0] + [0.08, 0.1, -0.05]
    task = TcpTask(arm, goal)
    log = execute(model, data, TaskSpaceController(arm), task, LinearField(), duration=3.0,
                  control_dt=0.004)
    a = log.arrays()
    err = np.linalg.norm(a["xi"], axis=1)
    assert a["t"].shape == (750,) and a["xi"].shape == (750, 3)
    assert err[-1] < 0.01 * err[0] + 1e-3
    np.testing.assert_allclose(a["xi_dot"][0], -2.0 * a["xi"][0])


def test_loop_with_a_learned_model_reaches_the_demonstrated_goal(rig):
    model, data, arm = rig
    # Demonstrations of the same linear field from three starts, learned by a real GeoGMM.
    starts = [np.array([0.1, -0.1, 0.05]), np.array([-0.1, 0.12, 0.0]), np.array([0.05, 0.1, -0.1])]
    X = [s * np.exp(-2.0 * np.linspace(0, 3, 150))[:, None] for s in starts]
    gmm = GeoGMM(n_components=2, random_state=0).fit(X, [-2.0 * x for x in X])
    goal = arm.ee_pose()[0] + [0.08, -0.09, 0.04]
    log = execute(model, data, TaskSpaceController(arm), TcpTask(arm, goal), gmm, duration=3.0)
    err = np.linalg.norm(log.arrays()["xi"], axis=1)
    assert err[-1] < 0.1 * err[0]


def test_control_period_must_be_a_multiple_of_the_physics_step(rig):
    model, data, arm = rig
    task = TcpTask(arm, arm.ee_pose()[0])
    with pytest.raises(ValueError, match="whole multiple"):
        execute(model, data, TaskSpaceController(arm), task, LinearField(), duration=0.1,
                control_dt=0.003)
    with pytest.raises(ValueError, match="duration"):
        execute(model, data, TaskSpaceController(arm), task, LinearField(), duration=0.0)
