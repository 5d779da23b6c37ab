"""Handing over objects to a person (paper Sec. IV-D, Table II, Fig. 4).

ξ = (x, y, z, o): the TCP relative to the person's (perceived) grip point and the gripper's opening
set-point relative to the grasp; ρ = the wrist force norm relative to its first reading. Five
teacher demonstrations with three objects and one hand position (the teacher is jostled a little
on the way, as a kinesthetic teacher is). Test: 25 runs per approach drawn from five *other*
objects × two start positions × four hand positions, with random pushes on the object during
transport, a person who grasps after a random reaction delay, and a hand-pose detector that is
occasionally wrong (the paper's reason for its geometry failures) and looks again 10 times a
second, as the paper's online re-planning does (:class:`~.handover_task.HandDetector`). The same
run settings are used for every approach.

- GeoGMM: :class:`~taskgames.learn.ds.GeoGMM` on ξ (opens the gripper where the demonstrations
  opened it).
- ThGMM: :class:`~taskgames.learn.ds.ThGMM` — GeoGMM on the position part of ξ plus a static,
  user-defined threshold on ρ that opens the gripper.
- ExtGMM: :class:`~taskgames.learn.ds.ExtGMM` on (ξ, ρ) (eq. 9).

All three are the unconstrained GMR models with the paper's two components (and a covariance
regulariser of 1 % of each column's variance); the SEDS-constrained variants co-converge the
opening with the position (they open from the first step), see docs/robot.md.

The task in the control loop and Table II's outcome of a run are in
:mod:`taskgames.experiments.handover_task`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace

import numpy as np

from taskgames.control.loop import execute
from taskgames.control.taskspace import TaskSpaceController
from taskgames.experiments.common import (
    Demo,
    demo_from_log,
    output_dir,
    print_table,
    progress,
    select_components,
)
from taskgames.experiments.handover_task import (
    DEADBAND,
    DETECT_RATE,
    FAR,
    NEAR,
    RELEASED,
    SLIPPED,
    HandDetector,
    HandoverTask,
    Push,
    classify,
    draw_detection_error,
)
from taskgames.learn.ds import ExtGMM, GeoGMM, ThGMM
from taskgames.players.teachers import HandoverTeacher
from taskgames.sim.person import Person
from taskgames.sim.scenes import (
    HAND_TEST,
    HAND_TRAIN,
    HANDOVER_STARTS,
    TEST_OBJECTS,
    TRAIN_OBJECTS,
    handover_scene,
)

log = logging.getLogger(__name__)

PAPER_TABLE_II = {"GeoGMM": (25, 2, 11, 0, "48%"), "ThGMM": (25, 3, 0, 8, "56%"),
                  "ExtGMM": (25, 3, 0, 0, "88%")}
THRESHOLD = 5.0
"""ThGMM's static force threshold (N)."""
REG_COVAR = 0.01
MAX_SPEED = np.array([0.4, 0.4, 0.4, 0.2])
DELAY = (0.4, 2.4)
"""The person's reaction time after the object arrives within reach, uniform (s)."""
PUSH_PROBABILITY = 0.6
"""Share of test runs with an external push (6–20 N, 0.1–0.3 s) during transport."""
CONTROL_DT = 0.01
"""100 Hz control (physics at 500 Hz): 75 runs must fit in the time budget on two cores."""
NOSLIP_ITERATIONS = 10
"""MuJoCo's noslip post-solver on the handover scene. Without it the soft contact model lets a
held object creep through the closed fingers (≈3 mm/s after a push has shifted it), so in 2 of
the 25 runs the object slid 2 cm out of a grip that never opened and counted as dropped."""


@dataclass(frozen=True)
class RunSetting:
    """Everything random about one handover run, drawn once from the seed."""

    object_index: int
    start_index: int
    hand_index: int
    delay: float
    pushes: tuple[Push, ...]
    perception_error: tuple[float, float, float]
    detector_seed: int = 0
    """Seed of the hand detector's later detections (:class:`HandDetector`)."""


class ThresholdPolicy:
    """ThGMM in the loop: its geometric motion for the TCP and, once its gate opens (force at or
    above the threshold), the gripper opens all the way.
    """

    def __init__(self, model: ThGMM, *, open_rate: float = 0.05, open_by: float = 0.05) -> None:
        self.motion = model
        self.open_rate, self.open_by = open_rate, open_by
        self.latched = False

    def reset(self) -> None:
        """Close the gate again (a new run)."""
        self.latched = False

    def velocity(self, x, rho=None) -> np.ndarray:
        """ThGMM's TCP velocity, and the opening rate once the gate has opened.

        Parameters
        ----------
        x : array_like, shape (4,)
            ξ of :class:`HandoverTask`.
        rho : array_like, shape (1,) or None
            The force; the gate latches open the first time it passes the threshold.

        Returns
        -------
        ndarray, shape (4,)
            The geometric model's velocity for x[:3] and ``open_rate`` (until ``open_by``) or 0.
        """
        v = self.motion.velocity(x[:3])
        if rho is not None and self.motion.gate_one(rho):
            self.latched = True
        return np.concatenate([v, [self.open_rate if self.latched and x[3] < self.open_by
                                   else 0.0]])


@dataclass
class HandoverResult:
    """One handover run (:func:`run_setting`), a row of Table II.

    Attributes
    ----------
    outcome : str
        "success", "geometry", "dropped" or "forces" (see :func:`classify`).
    setting : RunSetting
    release_time, grasp_time : float or None
        When the robot let go and when the person grasped (s); None if it never happened.
    t, distance, opening, force : ndarray, shape (n,)
        Per control step: time (s), TCP distance to the perceived hand (m), opening set-point
        (m) and the relative wrist force (N).
    """

    outcome: str  # "success" | "geometry" | "dropped" | "forces"
    setting: RunSetting
    release_time: float | None
    grasp_time: float | None
    t: np.ndarray = field(repr=False)
    distance: np.ndarray = field(repr=False)
    opening: np.ndarray = field(repr=False)
    force: np.ndarray = field(repr=False)


def _run(policy, obj, *, start, hand, delay, pushes=(), perceived=None, detector=None,
         duration: float = 7.0, leave: float = 0.15) -> tuple[HandoverTask, dict]:
    scene = handover_scene(obj, start=start, hand=hand)
    scene.model.opt.noslip_iterations = NOSLIP_ITERATIONS
    person = Person(scene, delay=delay, leave=leave)
    task = HandoverTask(scene, person, pushes=pushes, perceived_hand=perceived,
                        detector=detector)
    ctl = TaskSpaceController(scene.arm)
    if hasattr(policy, "reset"):
        policy.reset()
    ex = execute(scene.model, scene.data, ctl, task, policy, duration=duration,
                 control_dt=CONTROL_DT, max_speed=MAX_SPEED)
    return task, ex.arrays()


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a success rate k/n (n > 0)."""
    p = k / n
    c = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    mid = p + z * z / (2 * n)
    den = 1 + z * z / n
    return float((mid - c) / den), float((mid + c) / den)


def draw_settings(rng: np.random.Generator, n_runs: int = 25) -> list[RunSetting]:
    """``n_runs`` (object, start, hand) combinations with their random disturbances: distinct
    up to the 40 combinations, then each combination again in a new random order (with new
    disturbances); the first runs do not depend on ``n_runs``. Each run's first hand detection
    is drawn by :func:`draw_detection_error`; its later detections come from its own seed
    (spawned from ``rng`` after the draws, so the settings' other draws are those of a detector
    that never looks again).
    """
    combos = [(o, s, h) for o in range(len(TEST_OBJECTS)) for s in range(len(HANDOVER_STARTS))
              for h in range(len(HAND_TEST))]
    picks: list[int] = []
    out = []
    for _ in range(n_runs):
        if not picks:
            picks = list(rng.permutation(len(combos)))
        o, s, h = combos[picks.pop(0)]
        pushes = []
        if rng.random() < PUSH_PROBABILITY:  # someone bumps into the robot on the way
            direction = rng.normal(size=3)
            direction /= np.linalg.norm(direction)
            pushes.append(Push(start=float(rng.uniform(0.3, 1.6)),
                               duration=float(rng.uniform(0.1, 0.3)),
                               force=tuple(float(v) for v in direction * rng.uniform(6, 20))))
        err = draw_detection_error(rng)
        out.append(RunSetting(o, s, h, delay=float(rng.uniform(*DELAY)), pushes=tuple(pushes),
                              perception_error=tuple(float(v) for v in err)))
    # Child streams: run i's seed is the same whatever n_runs, and rng's own stream is untouched.
    seeds = [int(child.integers(2**63)) for child in rng.spawn(len(out))]
    return [replace(st, detector_seed=sd) for st, sd in zip(out, seeds, strict=True)]


def run_setting(policy, setting: RunSetting, *, duration: float = 7.0,
                detect_rate: float = DETECT_RATE) -> HandoverResult:
    """One handover with ``policy`` under ``setting``, classified by :func:`classify`.

    The setting fixes the object, start, hand, reaction delay, pushes and the detections;
    ``detect_rate`` is how often the detector looks again (Hz; 0: only the first detection).
    """
    hand = HAND_TEST[setting.hand_index]
    rng = np.random.default_rng(setting.detector_seed) if detect_rate > 0 else None
    detector = HandDetector(setting.perception_error, rng, rate=detect_rate)
    task, a = _run(policy, TEST_OBJECTS[setting.object_index],
                   start=HANDOVER_STARTS[setting.start_index], hand=hand, delay=setting.delay,
                   pushes=setting.pushes, detector=detector, duration=duration)
    return HandoverResult(outcome=classify(task), setting=setting,
                          release_time=task.release_time, grasp_time=task.person.grasp_time,
                          t=a["t"], distance=np.linalg.norm(a["xi"][:, :3], axis=1),
                          opening=a["xi"][:, 3], force=a["rho"][:, 0])


def record_demos(*, seed: int = 0, rate: float = 100.0) -> list[Demo]:
    """Five kinesthetic demonstrations with the three training objects, hand at one place."""
    rng = np.random.default_rng(seed + 1000)
    demos = []
    # Starts "moderately similar" (paper): the two test starts and three a few cm around them.
    starts = (HANDOVER_STARTS[0], HANDOVER_STARTS[1], HANDOVER_STARTS[0] + [0.0, 0.06, 0.07],
              HANDOVER_STARTS[1] + [0.03, -0.06, -0.04], HANDOVER_STARTS[0] + [0.04, 0.1, 0.06])
    for i, (o, start) in enumerate(zip((0, 1, 2, 0, 1), starts, strict=True)):
        jostle = []
        for _ in range(2):
            direction = rng.normal(size=3)
            direction /= np.linalg.norm(direction)
            jostle.append(Push(float(rng.uniform(0.3, 1.5)), 0.2,
                               tuple(float(v) for v in direction * rng.uniform(3, 12))))
        task, a = _run(HandoverTeacher(), TRAIN_OBJECTS[o], start=start,
                       hand=HAND_TRAIN, delay=1.0 + 0.2 * i, pushes=jostle, duration=6.0,
                       leave=0.0)
        from taskgames.control.loop import ExecutionLog

        # The demonstration ends half a second after the gripper is open, at rest.
        opened = np.flatnonzero(a["xi"][:, 3] >= 0.048)
        end = int(opened[0]) + 40 if len(opened) else len(a["t"])
        ex = ExecutionLog(t=list(a["t"][:end]), xi=list(a["xi"][:end]), rho=list(a["rho"][:end]),
                          xi_dot=list(a["xi_dot"][:end]))
        demos.append(demo_from_log(ex, rate=rate))
        log.info("handover demo %d: %s", i, classify(task))
    return demos


def fit_models(demos: list[Demo], *, n_components=(2, 3, 4), seed: int = 0) -> dict:
    """The three approaches from the same demonstrations.

    ``n_components``: an int, or candidates from which each approach keeps the count whose
    open-loop rollouts best reproduce the demonstrations (:func:`select_components`).
    """
    X = [d.X for d in demos]
    X_dot = [d.X_dot for d in demos]
    R = [d.R for d in demos]
    cands = (n_components,) if isinstance(n_components, int) else tuple(n_components)
    kw = dict(random_state=seed, reg_covar=REG_COVAR)
    pos = [Demo(t=d.t, X=d.X[:, :3], R=d.R, X_dot=d.X_dot[:, :3]) for d in demos]
    geo, _, _ = select_components(lambda k: GeoGMM(n_components=k, **kw).fit(X, X_dot),
                                  demos, cands)
    th, _, _ = select_components(
        lambda k: ThGMM(n_components=k, feature_index=0, threshold=THRESHOLD, **kw).fit(
            [x[:, :3] for x in X], [v[:, :3] for v in X_dot], features=R), pos, cands)
    ext, _, _ = select_components(
        lambda k: ExtGMM(n_components=k, **kw).fit(X, X_dot, features=R,
                                                   feature_names=["force"]), demos, cands)
    return {"GeoGMM": geo, "ThGMM": ThresholdPolicy(th), "ExtGMM": ext}


def run(*, seed: int = 0, out=None, n_runs: int = 25, plot: bool = True,
        detect_rate: float = DETECT_RATE) -> dict:
    """The whole experiment; returns {"demos", "settings", "results": {name: [HandoverResult]}}.

    ``detect_rate``: how often the hand detector looks again (Hz; 0 keeps the first detection,
    the experiment before issue 19's fix).
    """
    demos = record_demos(seed=seed)
    models = fit_models(demos, seed=seed)
    settings = draw_settings(np.random.default_rng(seed), n_runs)
    results = {}
    with progress("handover runs", len(models) * len(settings)) as advance:
        for name, model in models.items():
            results[name] = []
            for st in settings:
                results[name].append(run_setting(model, st, detect_rate=detect_rate))
                advance()
    rows = []
    for name, rs in results.items():
        counts = {k: sum(r.outcome == k for r in rs) for k in ("geometry", "dropped", "forces")}
        ok = sum(r.outcome == "success" for r in rs)
        paper = PAPER_TABLE_II[name]
        lo, hi = wilson_interval(ok, len(rs))
        rows.append([name, len(rs), f"{counts['geometry']} ({paper[1]})",
                     f"{counts['dropped']} ({paper[2]})", f"{counts['forces']} ({paper[3]})",
                     f"{ok / len(rs):.0%} [{lo:.0%}, {hi:.0%}] ({paper[4]})"])
    print_table("Handover (Table II): ours (paper)",
                ["Approach", "# Runs", "# Fails Geometry", "# Fails Dropped", "# Fails Forces",
                 "Success Rate [95 % Wilson CI]"], rows)
    res = {"demos": demos, "settings": settings, "results": results}
    if plot:
        path = output_dir(out, "handover")
        _plot(results, path / "handover.png")
        res["plot"] = path / "handover.png"
    return res


def _plot(results: dict, path) -> None:
    """Fig. 4-like: distance to the hand, opening and force over time for one run each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, len(results), figsize=(11, 6), sharex=True)
    for col, (name, rs) in enumerate(results.items()):
        r = rs[0]
        axes[0, col].plot(r.t, 100 * r.distance)
        axes[0, col].set_title(f"{name} (run 1: {r.outcome})")
        axes[1, col].plot(r.t, 100 * r.opening, c="tab:green")
        axes[2, col].plot(r.t, r.force, c="tab:orange")
        for ax in axes[:, col]:
            if r.grasp_time is not None:
                ax.axvline(r.grasp_time, ls="--", c="k", lw=0.8)
            for p in r.setting.pushes:
                ax.axvspan(p.start, p.start + p.duration, color="r", alpha=0.15)
        axes[2, col].set_xlabel("time (s)")
    axes[0, 0].set_ylabel("to hand (cm)")
    axes[1, 0].set_ylabel("opening (cm)")
    axes[2, 0].set_ylabel("Δ‖f‖ (N)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# The task's names are part of this module's interface too (tests and notes use them from here).
__all__ = ["CONTROL_DT", "DEADBAND", "DELAY", "DETECT_RATE", "FAR", "MAX_SPEED", "NEAR",
           "NOSLIP_ITERATIONS", "PAPER_TABLE_II", "PUSH_PROBABILITY", "REG_COVAR", "RELEASED",
           "SLIPPED", "THRESHOLD", "HandDetector", "HandoverResult", "HandoverTask", "Push",
           "RunSetting", "ThresholdPolicy", "classify", "draw_settings", "fit_models",
           "record_demos", "run", "run_setting", "wilson_interval"]
