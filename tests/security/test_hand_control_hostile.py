"""Red team for the hand's packed controller (sim.hand_pid.hand_control, issue 15): whatever a
stranger's browser sends, what reaches the compiled step is a 3-vector inside the workspace and
a unit quaternion, the packed buffer never takes a malformed command, and the kitchen stays
finite with the hand inside its box."""

from __future__ import annotations

import numpy as np
import pytest

from taskgames.players.play import observe
from taskgames.sim.hand import HandCommand
from taskgames.sim.kitchen import Kitchen
from taskgames.web.person import WORKSPACE, PersonInput
from taskgames.web.protocol import ProtocolError, parse_message


def _kitchen() -> Kitchen:
    k = Kitchen(container="mug", n_particles=16, viscosity=3, rng=np.random.default_rng(0))
    k.settle(0.05)
    return k


HOSTILE = [
    '{"type": "target", "seq": 1, "pos": [1e300, -1e300, 1e300], "tilt": 1e300, "grip": 1}',
    '{"type": "target", "seq": 1, "pos": [NaN, 0, 0], "tilt": 0, "grip": 0}',
    '{"type": "target", "seq": 1, "pos": [Infinity, 0, 0], "tilt": 0, "grip": 0}',
    '{"type": "target", "seq": 1, "pos": [0, 0], "tilt": 0, "grip": 0}',
    '{"type": "target", "seq": 1, "pos": [0, 0, 0, 0], "tilt": 0, "grip": 0}',
    '{"type": "target", "seq": 1, "pos": "0,0,0", "tilt": 0, "grip": 0}',
    '{"type": "input", "seq": 1, "move": [NaN, 1, 1], "tilt": 0, "grip": 0}',
    '{"type": "input", "seq": 1, "move": [1, 1], "tilt": 0, "grip": 0}',
]


@pytest.mark.parametrize("text", HOSTILE)
def test_hostile_messages_never_reach_the_controller_malformed(text):
    """Each message is refused with a one-line ProtocolError, or becomes a command the packed
    step can take; in both cases the simulation stays finite."""
    k = _kitchen()
    person = PersonInput(k.hand.pose(k.data)[0])
    try:
        msg = parse_message(text)
    except ProtocolError as exc:
        assert "\n" not in str(exc)
        msg = None
    if msg is not None:
        if msg["type"] == "target":
            person.set_target(msg["pos"], msg["tilt"], msg["grip"], msg["seq"])
        else:
            person.set_velocity(msg["move"], msg["tilt"], msg["grip"], msg["seq"])
    cmd = None
    for step in range(300):
        if step % 10 == 0:
            cmd = person.command(observe(k))
            assert cmd.pos.shape == (3,) and np.all(np.isfinite(cmd.pos))
            assert abs(float(np.linalg.norm(cmd.quat)) - 1.0) < 1e-9
        k.step(cmd)
    assert np.all(np.isfinite(k.data.qpos)) and np.all(np.isfinite(k.data.qvel))
    pos = k.hand.pose(k.data)[0]
    # The target is clamped to the box; the hand follows it within its controller's lag.
    lo, hi = np.array(WORKSPACE.lo), np.array(WORKSPACE.hi)
    assert np.all(pos >= lo - 0.1) and np.all(pos <= hi + 0.1)


@pytest.mark.parametrize("pos, quat", [
    ([0.0, 0.0], [1.0, 0, 0, 0]),              # too short: the step would read past it
    ([0.0, 0.0, 0.8, 1.0], [1.0, 0, 0, 0]),    # too long
    ([0.0, 0.0, 0.8], [1.0, 0, 0]),            # a quaternion of 3
])
def test_a_malformed_command_is_refused_not_read_past_its_end(pos, quat):
    """Before the packed buffer, a 2-vector target reached the compiled step, which read past
    its end; now the command is refused when it is copied into the buffer, and the hand's
    state is untouched."""
    k = _kitchen()
    before = k.data.qvel.copy()
    with pytest.raises(ValueError, match="needs pos of 3 and quat"):
        k.hand.control(k.data, HandCommand(pos=np.array(pos), quat=np.array(quat), grip=0.0),
                       k.model.opt.timestep)
    assert np.array_equal(k.data.qvel, before)
