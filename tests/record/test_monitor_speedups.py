"""The cheaper per-step paths (issue 15) give the same floats as the plain computations."""

from __future__ import annotations

import mujoco
import numpy as np

from taskgames.record.world_monitor import WorldMonitor
from taskgames.sim.hand import HandCommand
from taskgames.sim.kitchen import Kitchen
from taskgames.sim.liquid import ANGULAR_DAMPING, LINEAR_DRAG


def _kitchen(seed: int = 0) -> Kitchen:
    return Kitchen(container="mug", n_particles=16, viscosity=5, rng=np.random.default_rng(seed))


def test_viscosity_is_the_two_scalings_bit_for_bit():
    k = _kitchen()
    k.settle(0.05)
    v0 = k.data.qvel[k.liquid._qvel_slice].reshape(k.liquid.n, 6).copy()
    assert np.abs(v0).max() > 0
    k.liquid.apply_viscosity(k.data)
    v1 = k.data.qvel[k.liquid._qvel_slice].reshape(k.liquid.n, 6)
    expect = v0.copy()
    expect[:, :3] *= 1.0 - LINEAR_DRAG * 5
    expect[:, 3:] *= 1.0 - ANGULAR_DAMPING * 5
    assert np.array_equal(v1, expect)
    # A second MjData of the same model is damped, not the first one's cached view.
    d2 = mujoco.MjData(k.model)
    d2.qvel[:] = 1.0
    k.liquid.apply_viscosity(d2)
    assert d2.qvel[k.liquid._qvel_slice][0] == 1.0 - LINEAR_DRAG * 5
    assert np.array_equal(k.data.qvel[k.liquid._qvel_slice].reshape(-1, 6), v1)


def test_static_objects_boxes_equal_the_per_sample_ones():
    k = _kitchen()
    mon = WorldMonitor(k.model)
    groups = mon._boxes._groups
    assert any(g.static for g in groups) and any(not g.static for g in groups)
    cmd = HandCommand(pos=k.hand.pose(k.data)[0] + [0.0, 0.05, 0.0], quat=[1, 0, 0, 0], grip=0)
    for _ in range(40):
        k.step(cmd)
        mon.sample(k.data)
    _, fast = mon.states()
    for g in groups:
        g.static = False  # every sample computed from its own poses
    _, slow = mon.states()
    assert np.array_equal(fast, slow)
    names = list(mon.names)
    # The hand moved and its box with it; the table's stayed.
    hand, table = names.index("hand"), names.index("table")
    assert not np.array_equal(fast[0, hand, 13:], fast[-1, hand, 13:])
    assert np.array_equal(fast[0, table, 13:], fast[-1, table, 13:])


def test_hand_follows_a_new_command_object_each_time():
    """The controller converts a command once per object: a new command is seen at once."""
    k = _kitchen()
    p, q = k.hand.pose(k.data)
    for _ in range(50):
        k.step(HandCommand(pos=p + [0.0, 0.0, 0.05], quat=q, grip=0.0))
    up = k.hand.pose(k.data)[0][2]
    for _ in range(150):
        k.step(HandCommand(pos=p - [0.0, 0.0, 0.05], quat=q, grip=0.0))
    assert up > p[2] and k.hand.pose(k.data)[0][2] < up


def _hold_still(k: Kitchen, steps: int, *monitors) -> None:
    """Step ``k`` with the hand held where it is, sampling ``monitors`` after each step."""
    cmd = HandCommand(pos=k.hand.pose(k.data)[0], quat=k.hand.pose(k.data)[1], grip=0.0)
    for _ in range(steps):
        k.step(cmd)
        for mon in monitors:
            mon.sample(k.data)


def test_contact_monitor_reads_each_mjdata_it_is_given():
    """The in-place views of the contact array follow a new MjData (e.g. after a reset)."""
    from taskgames.record.contact_monitor import ContactMonitor

    k = _kitchen()
    both, alone = ContactMonitor(k.model), ContactMonitor(k.model)
    _hold_still(k, 30, both)
    first = both.pair_states()[0].size
    assert first > 0
    d2 = mujoco.MjData(k.model)
    mujoco.mj_forward(k.model, d2)
    for _ in range(30):
        mujoco.mj_step(k.model, d2)
        both.sample(d2)
        alone.sample(d2)
    step, slot, vals = both.pair_states()
    step2, slot2, vals2 = alone.pair_states()
    assert step2.size > 0
    assert np.array_equal(step[first:] - 30, step2)
    pairs, pairs2 = both.pairs(), alone.pairs()
    assert np.array_equal(pairs[slot[first:]], pairs2[slot2])
    assert np.array_equal(vals[first:], vals2)


def test_compiled_world_states_equal_the_numpy_expressions():
    """world_states + fill_states give the floats of the numpy computation they replaced."""
    k = Kitchen(container="mug", n_particles=16, viscosity=5, rng=np.random.default_rng(3))
    k.settle(0.05)
    mon = WorldMonitor(k.model)
    cmd = HandCommand(pos=k.hand.pose(k.data)[0] + [0.03, 0.05, 0.02], quat=[0.9, 0.1, 0.3, 0.1],
                      grip=0.0)
    for _ in range(120):
        k.step(cmd)
        mon.sample(k.data)
    _, got = mon.states()
    n = mon._n
    X = np.empty_like(got)
    pos = mon._xpos[:n, mon._roots]
    X[..., 0:3] = pos
    X[..., 3:7] = mon._xquat[:n, mon._roots]
    cvel = mon._cvel[:n, mon._roots]
    X[..., 7:10] = cvel[..., 3:]
    X[..., 10:13] = cvel[..., :3]
    arm = mon._xpos[:n, mon._arm_body] - mon._com[:n, mon._arm_tree]
    X[:, mon._arm_obj, 7:10] = cvel[:, mon._arm_obj, 3:] - np.cross(arm, cvel[:, mon._arm_obj, :3])
    mon._boxes.fill(X[..., 13:16], X[..., 16:19], mon._xpos[:n], mon._xquat[:n], pos)
    assert mon._arm_obj.size > 0
    assert np.array_equal(got, X)
    hand = list(mon.names).index("hand")
    assert not np.array_equal(got[0, hand], got[-1, hand])  # it moved and turned


def test_monitors_pickled_mid_trial_follow_the_unpickled_data():
    """Views into MjData are not pickled as stale copies: a copy rebinds at its next sample."""
    import pickle

    from taskgames.record.contact_monitor import ContactMonitor

    k = _kitchen()
    world, contacts = WorldMonitor(k.model), ContactMonitor(k.model)
    _hold_still(k, 20, world, contacts)
    data2, world2, contacts2 = pickle.loads(pickle.dumps((k.data, world, contacts)))
    for _ in range(20):
        mujoco.mj_step(k.model, k.data)
        mujoco.mj_step(k.model, data2)
        for mon, d in ((world, k.data), (world2, data2), (contacts, k.data), (contacts2, data2)):
            mon.sample(d)
    assert np.array_equal(world.states()[1], world2.states()[1])
    for a, b in zip(contacts.pair_states(), contacts2.pair_states(), strict=True):
        assert np.array_equal(a, b)
