"""The kitchen scene: structure, viscosity model, filling, hand control, grasp."""

import mujoco
import numpy as np
import pytest

from taskgames.sim.containers import BOTTLE, MUG
from taskgames.sim.hand import HandCommand
from taskgames.sim.kitchen import Kitchen
from taskgames.sim.liquid import ANGULAR_DAMPING, LINEAR_DRAG, Liquid, check_viscosity
from taskgames.sim.physics import TIMESTEP


def kitchen(**kw):
    kw.setdefault("rng", np.random.default_rng(0))
    kw.setdefault("n_particles", 30)
    return Kitchen(**kw)


def test_scene_has_named_objects_and_paper_timestep():
    k = kitchen(container="mug")
    for name in ("table", "pancake_maker", "mug", "hand", "particle_000", "particle_029"):
        assert k.model.body(name).id > 0
    assert k.model.opt.timestep == TIMESTEP == 0.001
    assert k.model.opt.solver == mujoco.mjtSolver.mjSOL_CG
    meta = k.objects_meta()
    assert meta["mug"]["type"] == "container" and meta["particle_003"]["part_of"] == "mix"
    assert meta["mix"]["members"][0] == "particle_000"


def test_hand_gravity_is_compensated():
    k = kitchen()
    hand = k.model.body("hand").id
    assert k.model.body_gravcomp[hand] == 1.0


@pytest.mark.parametrize("level", [0, 9, 2.5, "3", True])
def test_viscosity_level_is_checked(level):
    with pytest.raises(ValueError, match="viscosity level must be an integer 1..8"):
        check_viscosity(level)


def test_unknown_container_names_the_choices():
    with pytest.raises(ValueError, match=r"container must be one of \['bottle', 'mug'\]"):
        kitchen(container="teapot")


@pytest.mark.parametrize("level", [1, 4, 8])
def test_viscosity_damps_angular_velocity_exactly_as_the_paper(level):
    k = kitchen(viscosity=level)
    liquid: Liquid = k.liquid
    sl = liquid._qvel_slice
    rng = np.random.default_rng(1)
    before = rng.normal(size=sl.stop - sl.start)
    k.data.qvel[sl] = before
    liquid.apply_viscosity(k.data)
    after = k.data.qvel[sl].reshape(-1, 6)
    b = before.reshape(-1, 6)
    np.testing.assert_allclose(after[:, 3:], b[:, 3:] * (1 - ANGULAR_DAMPING * level))
    np.testing.assert_allclose(after[:, :3], b[:, :3] * (1 - LINEAR_DRAG * level))


def test_runnier_mix_rebounds_more():
    runny = Liquid(n=1, viscosity=1).damping_ratio
    thick = Liquid(n=1, viscosity=8).damping_ratio
    assert 0 < runny < thick < 1


@pytest.mark.parametrize("container", [MUG, BOTTLE])
def test_fill_positions_lie_inside_the_inner_volume(container):
    pts = container.fill_positions(80, 0.005, np.random.default_rng(0))
    assert pts.shape == (80, 3)
    assert np.all(np.hypot(pts[:, 0], pts[:, 1]) <= container.inner_radius)
    assert np.all(pts[:, 2] > container.wall) and np.all(pts[:, 2] < container.body_height)
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(80)
    assert d.min() > 2 * 0.005 * 0.99  # no two particles start overlapping


def test_too_many_particles_is_a_clear_error():
    with pytest.raises(ValueError, match="do not fit in the mug"):
        MUG.fill_positions(5000, 0.005, np.random.default_rng(0))


def test_settled_mix_stays_in_the_container():
    k = kitchen(n_particles=40)
    k.settle(0.4)
    counts = k.particle_counts()
    assert counts == {"on_maker": 0, "in_container": 40, "spilled": 0}


def test_hand_pid_reaches_a_target_pose():
    k = kitchen(n_particles=1)
    pos, _ = k.hand.pose(k.data)
    target = pos + np.array([0.05, 0.03, 0.04])
    q = np.array([np.cos(0.3), np.sin(0.3), 0, 0])  # 34° about x
    for _ in range(1500):
        k.step(HandCommand(pos=target, quat=q, grip=0.0))
    p, qq = k.hand.pose(k.data)
    assert np.linalg.norm(p - target) < 2e-3
    assert abs(abs(np.dot(qq, q)) - 1) < 1e-4


def test_grasp_lifts_the_mug_and_release_lets_go():
    k = kitchen(n_particles=10)
    k.settle(0.2)
    c_pos, _ = k.container_pose()
    grasp = c_pos + np.array([0, 0, 0.045])
    ident = np.array([1.0, 0, 0, 0])
    plan = [(grasp + [0, -0.15, 0], 0.0, 800), (grasp, 0.0, 800), (grasp, 1.0, 400),
            (grasp + [0, 0, 0.1], 1.0, 800)]
    for p, g, n in plan:
        for _ in range(n):
            k.step(HandCommand(pos=p, quat=ident, grip=g))
    assert k.hand.holding
    lifted, _ = k.container_pose()
    assert lifted[2] - c_pos[2] > 0.08
    for _ in range(300):
        k.step(HandCommand(pos=grasp + [0, 0, 0.1], quat=ident, grip=0.0))
    assert not k.hand.holding
    for _ in range(700):
        k.step(HandCommand(pos=grasp + [0, -0.15, 0.1], quat=ident, grip=0.0))
    fallen, _ = k.container_pose()
    assert fallen[2] < lifted[2] - 0.05


def test_an_unstable_simulation_is_reported_not_reset_silently():
    from taskgames.sim.kitchen import SimulationError

    k = kitchen(n_particles=5)
    pos, quat = k.hand.pose(k.data)
    k.data.qvel[k.liquid._qvel_slice][:3] = np.nan  # what a blown-up integrator leaves
    with pytest.raises(SimulationError, match="became unstable"):
        for _ in range(50):
            k.step(HandCommand(pos=pos, quat=quat, grip=0.0))
