"""The message parser, the frame format and the person's input source, without a server."""

from __future__ import annotations

import json

import numpy as np
import pytest

from taskgames.players.base import Observation
from taskgames.players.scripted import tilt_quat
from taskgames.web.person import DEADMAN, MOVE_SPEED, WORKSPACE, PersonInput
from taskgames.web.progress import container_tilt
from taskgames.web.protocol import (
    FRAME_HEADER_BYTES,
    MAX_MESSAGE_BYTES,
    ProtocolError,
    pack_frame,
    parse_message,
    unpack_frame,
)


def _obs(t: float = 0.0) -> Observation:
    z = np.zeros(3)
    q = np.array([1.0, 0, 0, 0])
    return Observation(time=t, hand_pos=z, hand_quat=q, container_pos=z, container_quat=q,
                       on_maker=0, in_container=0, spilled=0, holding=False)


@pytest.mark.parametrize("raw, needle", [
    ("", "not valid JSON"),
    ("[" * 100_000, "over the limit"),
    ('"hello"', "JSON object"),
    ('{"type": 3}', "unknown message type 3"),
    ('{"type": "input", "move": [0, 0]}', "move must be a list of 3"),
    ('{"type": "input", "move": [0, 0, true]}', "move[2] must be a number"),
    ('{"type": "input", "move": [0, 0, 0], "tilt": NaN}', "tilt must be a finite number"),
    ('{"type": "target", "pos": [0, 0, -Infinity]}', "pos[2] must be a finite number"),
    ('{"type": "target", "pos": [0, 0, 1], "tilt": 1e9}', "plausible range"),
    ('{"type": "input", "seq": 1.5, "move": [0, 0, 0]}', "seq must be an integer"),
    ('{"type": "input", "seq": 4294967296, "move": [0, 0, 0]}', "seq must be an integer"),
    ('{"type": "ping", "t": "now"}', "t must be a number"),
])
def test_bad_messages_are_refused_with_a_reason(raw, needle):
    with pytest.raises(ProtocolError, match=None) as exc:
        parse_message(raw)
    assert needle in str(exc.value)


def test_good_messages_are_normalised():
    m = parse_message(json.dumps({"type": "input", "seq": 7, "move": [1, 0, -1], "tilt": 0.5,
                                  "grip": 1}))
    assert m["seq"] == 7 and m["move"].tolist() == [1.0, 0.0, -1.0] and m["grip"] == 1.0
    assert parse_message('{"type": "finish", "extra": 1}') == {"type": "finish"}
    assert len(json.dumps({"type": "ping", "pad": "x" * (MAX_MESSAGE_BYTES - 40)})) < \
        MAX_MESSAGE_BYTES
    with pytest.raises(ProtocolError):
        parse_message(b'{"type": "finish"}')


def test_frame_round_trip():
    bodies = np.arange(28, dtype=float).reshape(4, 7)
    parts = np.arange(6, dtype=float).reshape(2, 3) / 10
    buf = pack_frame(frame=5, seq=9, trial=2, flags=3, stage=1,
                     counts={"on_maker": 4, "in_container": 70, "spilled": 6}, sim_time=1.25,
                     applied_at=123.5, target=np.array([0.1, 0.2, 0.9]), tilt=45.0, grip=1.0,
                     rtf=0.98, bodies=bodies, particles=parts)
    assert len(buf) == FRAME_HEADER_BYTES + 4 * (28 + 6)
    f = unpack_frame(buf)
    assert (f["frame"], f["seq"], f["trial"], f["flags"], f["stage"]) == (5, 9, 2, 3, 1)
    assert (f["on_maker"], f["in_container"], f["spilled"]) == (4, 70, 6)
    assert f["sim_time"] == 1.25 and f["applied_at"] == 123.5
    np.testing.assert_allclose(f["bodies"], bodies)
    np.testing.assert_allclose(f["particles"], parts, rtol=1e-6)
    with pytest.raises(ValueError, match="not a taskgames frame"):
        unpack_frame(b"\0" * len(buf))


def test_person_input_integrates_clamps_and_stops_without_messages():
    clock = [0.0]
    src = PersonInput(np.array([0.0, 0.0, 1.0]), clock=lambda: clock[0])
    src.set_velocity(np.array([5.0, 0.0, 0.0]), tilt_rate=1.0, grip=1.0, seq=3)  # clamped to 1
    cmd = src.command(_obs())
    assert cmd.pos[0] == pytest.approx(MOVE_SPEED * src.update_period)
    assert cmd.grip == 1.0 and src.applied_seq == 3
    for _ in range(1000):  # 10 s at full speed: stopped by the workspace wall
        cmd = src.command(_obs())
    assert cmd.pos[0] == pytest.approx(WORKSPACE.hi[0])
    np.testing.assert_allclose(cmd.quat, tilt_quat(WORKSPACE.tilt_hi))
    src.set_target(np.array([0.0, 0.0, -3.0]), tilt=-500.0, grip=0.0, seq=4)
    cmd = src.command(_obs())
    assert cmd.pos[2] == pytest.approx(WORKSPACE.lo[2]) and src.applied_seq == 4
    # A held key with no message for longer than the dead-man time stops the hand.
    src.set_velocity(np.array([0.0, 1.0, 0.0]), 0.0, 0.0, seq=5)
    y0 = src.command(_obs()).pos[1]
    clock[0] += DEADMAN + 0.1
    assert src.command(_obs()).pos[1] == pytest.approx(y0)
    assert not src.done()
    src.finish()
    src.command(_obs())
    assert src.done()


def test_container_tilt_of_the_hand_orientation():
    assert container_tilt(np.array([1.0, 0, 0, 0])) == pytest.approx(0.0)
    assert np.degrees(container_tilt(tilt_quat(100.0))) == pytest.approx(100.0)
