"""The floating hand: a palm and two fingers whose pose follows a target through a PID.

As in the paper (III-B) the hand's velocities are computed at every physics step (1 kHz) by a
PID controller on the pose error and applied to the hand, whose gravity is compensated. The
fingers are slide joints with position actuators and close on the container by friction.

Grasp assist (documented in the README): a grasp that pivots a full container about the line
through two finger contacts is not stable with MuJoCo's point contacts, so while the grip is
closed *and both fingers touch the container* a weld constraint holds the container at the pose
it had relative to the palm at that moment. Opening the grip releases the weld.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from taskgames.sim import hand_pid
from taskgames.sim.hand_pid import hand_control, pid_state, pid_update
from taskgames.sim.physics import surface_geom

_BOX = mujoco.mjtGeom.mjGEOM_BOX


@dataclass(frozen=True)
class HandCommand:
    """What an input source asks of the hand: target pose of the grasp frame and grip.

    ``pos`` shape (3,) in metres (world), ``quat`` shape (4,) (w, x, y, z), ``grip`` 0 open .. 1
    closed.
    """

    pos: np.ndarray
    quat: np.ndarray
    grip: float


def quat_error(q_target: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotation vector (3,), world frame, taking quaternion ``q`` to ``q_target`` (both (4,))."""
    dq = np.empty(4)
    qi = q * np.array([1.0, -1.0, -1.0, -1.0])
    mujoco.mju_mulQuat(dq, q_target, qi)
    if dq[0] < 0:
        dq = -dq
    v = np.empty(3)
    mujoco.mju_quat2Vel(v, dq, 1.0)
    return v


@dataclass
class PID:
    """A PID on 3-vectors; ``update(error, dt)`` returns the command as a tuple of 3 floats.

    Its state (integral, last error) is the array ``state`` (see ``sim.hand_pid``), which the
    hand's compiled step updates in place; :meth:`update` runs the same compiled arithmetic.
    """

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    limit: float = math.inf
    state: np.ndarray = field(default_factory=pid_state)

    def gains(self) -> np.ndarray:
        """(kp, ki, kd, limit, 2.0), shape (5,): the gains as ``sim.hand_pid`` reads them."""
        return np.array([self.kp, self.ki, self.kd, self.limit, 2.0], float)

    def update(self, error, dt: float) -> tuple[float, float, float]:
        """Advance the controller by ``dt`` seconds and return the command.

        Parameters
        ----------
        error : array_like, shape (3,)
            Target minus current value.
        dt : float
            Time since the last call (s).

        Returns
        -------
        tuple of 3 float
            ``kp e + ki ∫e + kd de/dt``, scaled down to norm ``limit`` when it is longer; the
            integral alone is kept within ``limit / ki`` (anti wind-up).
        """
        out = np.empty(3)
        pid_update(float(error[0]), float(error[1]), float(error[2]), float(dt), self.state,
                   self.gains(), out, 0)
        return (float(out[0]), float(out[1]), float(out[2]))

    def reset(self) -> None:
        """Forget the integral and the last error (start of a new trial)."""
        self.state[:] = 0.0


class Hand:
    """The hand entity. Its frame origin is the grasp point between the fingers.

    Parameters
    ----------
    finger_open : float
        Distance of each finger's inner face from the grasp axis when open (m).
    reach : float
        Distance from the grasp point back to the palm (m), so the palm sits outside the
        container it holds.
    """

    name = "hand"

    def __init__(self, *, finger_open: float = 0.06, reach: float = 0.05) -> None:
        self.finger_open = finger_open
        self.reach = reach
        # The controllers' states live in the compiled step's buffer (views of it).
        self._buf = np.zeros(hand_pid.BUFFER_SIZE)
        self.lin_pid = PID(kp=25.0, ki=2.0, kd=0.0, limit=1.2,
                           state=self._buf[hand_pid.LIN_STATE])
        self.ang_pid = PID(kp=25.0, ki=2.0, kd=0.0, limit=8.0,
                           state=self._buf[hand_pid.ANG_STATE])
        self._weld_target: str | None = None
        self._welded = False

    # --- building ---------------------------------------------------------------------------
    def add_to(self, spec: mujoco.MjSpec, *, pos, quat=(1, 0, 0, 0)) -> None:
        """Add the hand to ``spec``'s world body at ``pos``/``quat``.

        A gravity-compensated free body with palm, grasp site and two slide-jointed fingers with
        position actuators and pads.
        """
        body = spec.worldbody.add_body(name=self.name, pos=list(pos), quat=list(quat))
        body.gravcomp = 1.0
        body.add_freejoint(name="hand_free")
        rgba = [0.95, 0.75, 0.62, 1.0]
        surface_geom(body, name="palm", type=_BOX, size=[0.05, 0.012, 0.04],
                     pos=[0, -self.reach, 0], rgba=rgba, mass=0.4, friction=(1.0, 0.01, 0.001))
        body.add_site(name="grasp", pos=[0, 0, 0], size=[0.004, 0, 0])
        for side, sign in (("left", 1.0), ("right", -1.0)):
            f = body.add_body(name=f"finger_{side}", pos=[0, 0, 0])
            f.gravcomp = 1.0
            f.add_joint(
                name=f"finger_{side}_slide",
                type=mujoco.mjtJoint.mjJNT_SLIDE,
                axis=[sign, 0, 0],
                range=[0.0, self.finger_open],
                damping=5.0,
            )
            surface_geom(f, name=f"finger_{side}_pad", type=_BOX, size=[0.006, 0.03, 0.014],
                         pos=[sign * 0.006, -self.reach / 2, 0], rgba=rgba, mass=0.05,
                         friction=(1.0, 0.01, 0.001))
            act = spec.add_actuator(name=f"finger_{side}_act", target=f"finger_{side}_slide")
            act.trntype = mujoco.mjtTrn.mjTRN_JOINT
            act.set_to_position(kp=300.0, kv=10.0)
            act.forcerange = [-25.0, 25.0]
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [0.0, self.finger_open]

    def add_weld(self, spec: mujoco.MjSpec, target: str) -> None:
        """Declare the (inactive) grasp-assist weld between the palm and ``target``."""
        eq = spec.add_equality(name=f"grasp_{target}", type=mujoco.mjtEq.mjEQ_WELD,
                               objtype=mujoco.mjtObj.mjOBJ_BODY, name1=self.name, name2=target)
        eq.active = False
        # Stiff, so a full container does not sag in the hand when tilted.
        eq.solref = [0.004, 1.0]
        self._weld_target = target

    # --- binding to a compiled model --------------------------------------------------------
    def bind(self, model: mujoco.MjModel) -> None:
        """Look up the hand's joint, actuator, geom and weld ids in the compiled ``model``.

        Call once before :meth:`control`.
        """
        self._model = model
        self._body = model.body(self.name).id
        j = model.joint("hand_free")
        self._qpos = slice(int(j.qposadr[0]), int(j.qposadr[0]) + 7)
        self._qvel = slice(int(j.dofadr[0]), int(j.dofadr[0]) + 6)
        self._act = [model.actuator(f"finger_{s}_act").id for s in ("left", "right")]
        self._at = np.array([j.qposadr[0], j.dofadr[0], *self._act], np.int64)
        self._pads = {model.geom(f"finger_{s}_pad").id for s in ("left", "right")}
        self._pad_left = model.geom("finger_left_pad").id
        self._pad_right = model.geom("finger_right_pad").id
        self._finger_q = [model.joint(f"finger_{s}_slide").qposadr[0] for s in ("left", "right")]
        if self._weld_target is not None:
            self._eq = model.equality(f"grasp_{self._weld_target}").id
            self._target_body = model.body(self._weld_target).id
        self.lin_pid.reset()
        self.ang_pid.reset()

    def pose(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Grasp-frame position (3,) and quaternion (4,) in the world."""
        q = data.qpos[self._qpos]
        return q[:3].copy(), q[3:7].copy()

    def finger_opening(self, data: mujoco.MjData) -> float:
        """Sum of both finger slide positions in ``data`` (m): 0 when closed."""
        return float(sum(data.qpos[i] for i in self._finger_q))

    @property
    def holding(self) -> bool:
        """Whether the hand holds the container through its grasp weld."""
        return self._welded

    # --- control ----------------------------------------------------------------------------
    def _bind_data(self, data: mujoco.MjData) -> None:
        # MjData's own buffers (they live as long as ``data``): looking the arrays up anew
        # costs more than the controller's arithmetic at 1 kHz.
        self._data = data
        self._qpos_all, self._qvel_all, self._ctrl = data.qpos, data.qvel, data.ctrl
        self._cmd: HandCommand | None = None

    def control(self, data: mujoco.MjData, cmd: HandCommand, dt: float) -> None:
        """One 1 kHz controller step: PID on the pose error → hand velocity; finger targets."""
        if data is not getattr(self, "_data", None):
            self._bind_data(data)
        buf = self._buf
        if cmd is not self._cmd:
            # A command holds for several steps (10 ms of a player's update): convert it once.
            pos, quat = np.asarray(cmd.pos, float), np.asarray(cmd.quat, float)
            if pos.shape != (3,) or quat.shape != (4,):
                # The compiled step does not check bounds: it would read past a short array.
                raise ValueError(f"a hand command needs pos of 3 and quat (w, x, y, z) of 4 "
                                 f"values, got shapes {pos.shape} and {quat.shape}")
            buf[hand_pid.TARGET], buf[hand_pid.TARGET_QUAT] = pos, quat
            self._cmd = cmd
            self._cmd_grip = min(1.0, max(0.0, float(cmd.grip)))
            buf[hand_pid.LIN_GAIN] = self.lin_pid.gains()
            buf[hand_pid.ANG_GAIN] = self.ang_pid.gains()
            self._set_fingers()
        # One compiled call: the rotation vector from the hand's orientation to the target's
        # (as quat_error), both PIDs, the velocity written straight into qvel (the angular part
        # in the body frame, as a free joint has it) and the fingers' controls.
        hand_control(self._qpos_all, self._qvel_all, self._ctrl, buf, self._at, float(dt))
        if self._weld_target is not None and (self._cmd_grip > 0.5) != self._welded:
            self._update_weld(data, self._cmd_grip)
            self._set_fingers()
            self._ctrl[self._act[0]], self._ctrl[self._act[1]] = buf[hand_pid.FINGERS]

    def _set_fingers(self) -> None:
        """The fingers' controls for the grip and the weld now, into the compiled buffer."""
        if self._welded:
            # Once welded the fingers press with a fixed force (about 6 N at the grasp width):
            # the contact then stays closed instead of chattering, and the stiff weld keeps the
            # container from twisting under the pads.
            self._buf[hand_pid.FINGERS] = [max(gq - 0.02, 0.0) for gq in self._grip_q]
        else:
            finger = self.finger_open * (1.0 - self._cmd_grip)
            self._buf[hand_pid.FINGERS] = [finger, finger]

    def _fingers_touching(self, data: mujoco.MjData) -> bool:
        if data.ncon == 0:
            return False
        g = data.contact.geom
        b = self._model.geom_bodyid[g]
        tb = self._target_body
        # A pad touches the container when it is one geom of a contact and the container's
        # body the other's.
        pad = np.concatenate([g[:, 0][b[:, 1] == tb], g[:, 1][b[:, 0] == tb]])
        return bool(np.any(pad == self._pad_left) and np.any(pad == self._pad_right))

    def _update_weld(self, data: mujoco.MjData, grip: float) -> None:
        welded = self._welded
        if grip > 0.5 and not welded and self._fingers_touching(data):
            self._activate_weld(data)
        elif grip <= 0.5 and welded:
            data.eq_active[self._eq] = 0
            self._welded = False

    def _activate_weld(self, data: mujoco.MjData) -> None:
        m = self._model
        p1, q1 = data.xpos[self._body], data.xquat[self._body]
        p2, q2 = data.xpos[self._target_body], data.xquat[self._target_body]
        # relpose = pose of body2 in body1's frame, so the constraint holds the current pose.
        q1inv = np.empty(4)
        mujoco.mju_negQuat(q1inv, q1)
        rel_p = np.empty(3)
        mujoco.mju_rotVecQuat(rel_p, p2 - p1, q1inv)
        rel_q = np.empty(4)
        mujoco.mju_mulQuat(rel_q, q1inv, q2)
        m.eq_data[self._eq, 0:3] = 0.0
        m.eq_data[self._eq, 3:6] = rel_p
        m.eq_data[self._eq, 6:10] = rel_q
        m.eq_data[self._eq, 10] = 1.0
        data.eq_active[self._eq] = 1
        self._welded = True
        self._grip_q = [float(data.qpos[q]) for q in self._finger_q]
