"""The handover in the control loop (paper Sec. IV-D): the task that gives ξ and ρ, moves the
TCP and the gripper and steps the person and the pushes, and Table II's outcome of a run.

:mod:`taskgames.experiments.handover` draws the runs, fits the approaches and runs them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taskgames.control.loop import Task
from taskgames.control.taskspace import TaskSpaceController, orientation_error
from taskgames.sim.person import Person
from taskgames.sim.scenes import POUR_HAND_R, RobotScene
from taskgames.sim.sensors import GripperOpening, RelativeForce

RELEASED = 0.01
"""The gripper has let go once it is this much wider than the object (m)."""
SLIPPED = 0.02
"""The object has left the gripper once its centre is this far from the TCP (m)."""
DEADBAND = 0.01
"""Opening rates below this are not executed (m/s)."""
NEAR = 0.05
"""The person holds the object at the end when it is this close to their hand (m)."""
FAR = 0.10
"""Letting go farther than this from the hand is not a drop at the hand (m)."""
WRONG_DETECTION = 0.12
"""Share of the hand detector's detections that are wrong (the paper's geometry failures)."""
WRONG_RANGE = (0.06, 0.09)
"""How far off a wrong detection is (m), in a random direction across the person's view."""
DETECTION_NOISE = 0.004
"""Standard deviation of a correct detection per axis (m)."""
DETECT_RATE = 10.0
"""The detector's rate (Hz): the paper re-plans online from new detections."""
DETECT_WINDOW = 5
"""The robot's hand estimate is the per-axis median of this many latest detections."""


def draw_detection_error(rng: np.random.Generator) -> np.ndarray:
    """One detection's error, shape (3,) (m): wrong with probability :data:`WRONG_DETECTION`
    (:data:`WRONG_RANGE` off, in the y–z plane the camera sees), else Gaussian noise.
    """
    if rng.random() < WRONG_DETECTION:
        a = rng.uniform(0, 2 * np.pi)
        return np.array([0.0, np.cos(a), np.sin(a)]) * rng.uniform(*WRONG_RANGE)
    return rng.normal(scale=DETECTION_NOISE, size=3)


class HandDetector:
    """The robot's estimate of the person's grip point from repeated detections.

    The first detection's error is ``first_error`` (a run's setting fixes it); every
    ``1 / rate`` s the detector looks again, each new error drawn independently by
    :func:`draw_detection_error` from ``rng``. The estimate is the true hand plus the per-axis
    median of the last ``window`` errors, so a single wrong detection is outvoted once the
    detector has looked a few times (the paper: "new trajectory waypoints are determined in an
    online manner"). ``rate=0`` keeps the first detection for the whole run.

    Parameters
    ----------
    first_error : array_like, shape (3,)
    rng : numpy.random.Generator or None
        Source of the later detections (None only with ``rate=0``).
    rate : float
        Detections per second.
    window : int
        Detections the median takes.
    """

    def __init__(self, first_error, rng: np.random.Generator | None, *,
                 rate: float = DETECT_RATE, window: int = DETECT_WINDOW) -> None:
        if rate < 0 or window < 1:
            raise ValueError(f"need rate >= 0 Hz and window >= 1, got rate={rate!r}, "
                             f"window={window!r}")
        if rate > 0 and rng is None:
            raise ValueError("a detector that looks again (rate > 0) needs an rng")
        self.rng, self.rate, self.window = rng, float(rate), int(window)
        self.errors = [np.asarray(first_error, dtype=float)]
        self.next_time = 1.0 / rate if rate > 0 else np.inf

    def error(self, t: float) -> np.ndarray:
        """The estimate's error at time ``t`` (s), shape (3,): the median of the latest errors."""
        while t >= self.next_time:
            self.errors.append(draw_detection_error(self.rng))
            self.next_time += 1.0 / self.rate
        return np.median(self.errors[-self.window:], axis=0)


@dataclass(frozen=True)
class Push:
    """An external force on the object: start time (s), duration (s), force (N, world)."""

    start: float
    duration: float
    force: tuple[float, float, float]


class HandoverTask(Task):
    """ξ relative to the perceived hand; the person and the pushes act before each step.

    The hand is perceived through ``detector`` (:class:`HandDetector`); without one, through a
    single detection at ``perceived_hand`` (world, m; default: the true hand) kept for the run.
    """

    def __init__(self, scene: RobotScene, person: Person, *, pushes=(), perceived_hand=None,
                 detector: HandDetector | None = None):
        self.scene, self.data = scene, scene.data
        self.arm = scene.arm
        self.person = person
        self.pushes = tuple(pushes)
        self.obj = scene.extras["object_body"]
        self.width = scene.extras["object"].width
        self.mocap = scene.extras["hand"]
        true_hand = scene.data.mocap_pos[self.mocap].copy()
        if detector is None:  # one detection at the start, kept for the whole run
            first = (np.zeros(3) if perceived_hand is None
                     else np.asarray(perceived_hand, dtype=float) - true_hand)
            detector = HandDetector(first, None, rate=0.0)
        self.detector = detector
        self.force = RelativeForce(scene.arm)
        self.force.reset()
        self.gripper = GripperOpening(scene.arm)
        self.command = self.command0 = scene.extras["grip_command"]
        self.release_time: float | None = None
        self.release_distance: float | None = None
        self.min_distance = np.inf

    def observe(self, t: float) -> np.ndarray:
        """ξ at time ``t``, shape (4,).

        The TCP relative to the perceived hand (m) and the gripper's opening set-point relative to
        the grasp (m).
        """
        p, _ = self.arm.ee_pose()
        # The detections follow the hand (it moves when the person leaves), each with its error.
        hand = self.data.mocap_pos[self.mocap] + self.detector.error(t)
        # The opening is the gripper's set-point relative to the grasp: while the fingers still
        # squeeze the object the measured gap does not move, the set-point does.
        return np.array([*(p - hand), self.command - self.command0])

    def features(self, t: float) -> np.ndarray:
        """ρ at time ``t``, shape (1,): the wrist force norm relative to its first reading (N)."""
        return np.array([self.force.read()])

    def apply(self, xi, xi_dot, controller: TaskSpaceController, dt: float) -> None:
        """Move the TCP with ξ̇[:3] at a fixed orientation.

        Open the gripper with ξ̇[3] (never tighter than the grasp).
        """
        p, R = self.arm.ee_pose()
        w = 4.0 * orientation_error(R, POUR_HAND_R)
        controller.step(np.concatenate([xi_dot[:3], w]), dt)
        # The gripper takes an opening rate below DEADBAND as noise (a real gripper's command
        # resolution) and never squeezes harder than the grasp (the demonstrations only open).
        o_dot = xi_dot[3] if abs(xi_dot[3]) >= DEADBAND else 0.0
        self.command = min(max(self.command + o_dot * dt, self.command0), 0.14)
        self.arm.command_opening(self.command)

    def before_physics(self, t: float) -> None:
        """Step the person and the pushes; note the release and the closest approach."""
        d = self.data
        tcp = d.site_xpos[self.arm.ee_site_id]
        true_dist = float(np.linalg.norm(tcp - d.mocap_pos[self.mocap]))
        if self.release_time is None:
            self.min_distance = min(self.min_distance, true_dist)
            # Let go: the fingers are open, or the object has slipped out of the loosened grip.
            slipped = np.linalg.norm(d.xpos[self.obj] - tcp) > SLIPPED
            if self.arm.opening() > self.width + RELEASED or slipped:
                self.release_time, self.release_distance = t, true_dist
                self.person.notify_released(t)
        self.person.step(t)
        f = self.person.force.copy()
        for push in self.pushes:
            if push.start <= t < push.start + push.duration:
                f[:3] += push.force
        d.xfrc_applied[self.obj] = f


def classify(task: HandoverTask) -> str:
    """Table II's outcome of one run.

    geometry: the object never got within the person's reach; dropped: let go before the person
    held it, with no push around; forces: let go before the person held it during or just after
    a push (or far from the hand), or never let go although the person pulled.
    """
    person, d = task.person, task.data
    if task.release_time is None:
        return "geometry" if not person.grasped else "forces"
    if person.grasp_time is None or task.release_time < person.grasp_time:
        pushed = any(p.start <= task.release_time <= p.start + p.duration + 0.5
                     for p in task.pushes)
        return "forces" if pushed or task.release_distance > FAR else "dropped"
    held = np.linalg.norm(d.xpos[task.obj] - d.mocap_pos[task.mocap]) < NEAR
    return "success" if held else "dropped"
