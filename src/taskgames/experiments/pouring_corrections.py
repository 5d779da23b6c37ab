"""Corrective demonstrations for the pouring experiment (issue 19), human-gated DAgger style.

With three demonstrations the learned ExtGMM meets states no demonstration visited (it tilts
past the teacher's largest angle and passes the stopping height there; from a fuller cup it
tilts back too early: docs/learning.md). HG-DAgger (Kelly et al., 2019) adds data exactly where
the learner goes: the fitted model pours on the *training* settings while the teacher watches
(seeing the full view, :class:`~taskgames.experiments.pouring.PouringTask` with
``teacher_view``) and takes over as soon as it would have acted differently in a way that
matters; the rollout from the takeover on, recorded with ρ = (height,) like the other
demonstrations, is added to them and both models are fitted again (the same
:func:`~taskgames.experiments.pouring.fit_models`, so both stay stable by construction). The
test settings (150 particles from 0 / 10 / 40 %) are never among the correction settings.

Measured (issue 19, fixed-height teacher for demos and corrections, the demonstrations' three
settings, two rounds, :class:`Gate` defaults): ExtGMM ends at 81.0 / 83.25 / 81.0 % (seed 0),
75.0 / 82.5 / 85.5 (seed 1), 81.0 / 80.25 / 84.0 (seed 2) from 0 / 10 / 40 %, against 85.5 /
90.75 / 83.25, 87.0 / 88.5 / 80.25 and 78.0 / 91.5 / 69.75 without corrections: every pour
within 5.5 points of 80 % (before, 11.5), but not within the ±3 asked. Run with
``run(seed=s)``; off by default (:func:`taskgames.experiments.pouring.run` is unchanged).

With :class:`~taskgames.players.teachers.HeightPouringTeacher` (it sees the height only, and
leads more from a fuller cup) as demonstrator and corrector, ``run(seed=s,
teacher=functools.partial(HeightPouringTeacher, goal=P.GOAL))``: ExtGMM 75.75 / 81.0 / 78.0 %
(seed 0), 81.0 / 80.25 / 80.25 (seed 1), 79.5 / 84.75 / 75.75 (seed 2), worst 4.75, ±3 still
missed. Its stopping height depends on the height it started from (0.525 from an empty cup,
0.4575 from 30 %), which ρ = (height,) does not carry: the learner stops at 0.4575 from 0 %
too (seed 0). Two scene seeds per setting (worst 5.0 / 7.25 / 8.75 at seeds 0 / 1 / 2) or
the settings of :data:`MORE_SETTINGS` (seed 0: 77.25 / 85.5 / 73.5) were worse;
``Gate(margin=0.02)`` changed no takeover (the same figures).

``rho=`` gives the learner the rise since the pour's start too (what has been poured, measured
alike in demos, corrections and the robot's pours:
:func:`~taskgames.experiments.pouring.learner_rho`), with the same teacher: ρ = (height,
rise) ends at 79.5 / 82.5 / 63.0 % (seed 0), 82.5 / 83.25 / 75.75 (seed 1), 80.25 / 80.25 /
83.25 (seed 2), worst 17.0; with
:data:`MORE_SETTINGS` 75.0 / 80.25 / 62.25 and 75.0 / 78.0 / 62.25 (seeds 0, 1); ρ = (rise,)
alone 5.25 / 6.0 / 50.25 (seed 0; the stopping rule needs the start height as well). From
40 % the learner turns back at its start (an unseen (height, rise = 0)), and :class:`Gate`
lets a slow early return pass (no takeover from 30 or 50 % ending at 74-76 %). Off by default.
"""

from __future__ import annotations

import copy
import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from taskgames.control.loop import ExecutionLog
from taskgames.experiments import pouring as P
from taskgames.experiments.common import Demo, demo_from_log
from taskgames.players.teachers import PouringTeacher

log = logging.getLogger(__name__)

TRAIN_SETTINGS = tuple(zip(P.DEMO_SOURCES, P.DEMO_INITIAL, strict=True))
"""(source particles, initial height) where the learner pours under the teacher's watch: the
demonstrations' own settings (never a test setting: 150 particles from 0.1 or 0.4; 150 from 0
is the second demonstration's)."""
MORE_SETTINGS = TRAIN_SETTINGS + ((145, 0.2), (155, 0.5))
"""The demonstrations' settings and two more training settings between and beyond them."""


@dataclass
class Gate:
    """When the teacher takes over from the learner.

    At the first step at which:

    * the teacher's own rule says tilt back (it latched ``returning``) and the learner, still
      above ``min_theta`` (rad, where the cup pours), is not tilting back at least
      ``late_rate`` (rad/s, negative), or
    * the learner tilts beyond the teacher's pouring tilt by more than ``over`` (rad), or
    * the learner tilts back faster than ``early_rate`` (rad/s, negative) while the teacher
      would still tilt on, once above ``min_theta`` (rad), and the teacher's stopping rule
      would not fire even with ``margin`` more height (right at the teacher's own moment, a
      takeover would only record a tilt up before the return).
    """

    late_rate: float = -0.2
    over: float = 0.03
    early_rate: float = -0.3
    min_theta: float = 0.8
    margin: float = 0.05


@dataclass
class TakeoverPolicy:
    """The learner drives until the teacher takes over (:class:`Gate`); then the teacher does.

    The teacher watches every step (``velocity`` is called with the full view even while the
    learner drives), so its stopping rule latches exactly when it would have latched had it been
    pouring; the learner sees ρ[:1] (height) only, or with ``rho`` its features of that height
    (:func:`~taskgames.experiments.pouring.learner_rho`, the rise from the first height seen,
    the pour's first control step, as :class:`~taskgames.experiments.pouring.PouringTask`).
    """

    model: object
    teacher: PouringTeacher
    gate: Gate = field(default_factory=Gate)
    step: int = 0
    takeover: int | None = None
    """Control step of the takeover, None while the learner drives."""
    reason: str | None = None
    rho_mode: str = "height"
    h_start: float | None = None

    def velocity(self, x, rho=None) -> np.ndarray:
        """ξ̇ from the learner, or from the teacher from the takeover on; shape (2,)."""
        rho = np.atleast_1d(np.asarray(rho, dtype=float))
        v_teacher = self.teacher.velocity(x, rho)
        if self.h_start is None:
            self.h_start = float(rho[0])
        if self.takeover is None:
            seen = (rho[:1] if self.rho_mode == "height"
                    else P.learner_rho(rho[0], self.h_start, self.rho_mode, theta=x[1]))
            v_model = np.asarray(self.model.velocity(np.asarray(x), seen), dtype=float)
            reason = self._matters(x, rho, float(v_model[1]), float(v_teacher[1]))
            if reason is None:
                self.step += 1
                return v_model
            self.takeover, self.reason = self.step, reason
            log.info("teacher takes over at step %d (θ=%.3f, height=%.3f): %s", self.step,
                     x[1], rho[0], reason)
        self.step += 1
        return v_teacher

    def _would_return(self, x, rho: np.ndarray) -> bool:
        """Whether the teacher's rule fires at ``margin`` more height (asked of a copy)."""
        probe = copy.copy(self.teacher)
        rho = rho.copy()
        rho[0] += self.gate.margin
        probe.velocity(x, rho)
        return probe.returning

    def _matters(self, x, rho: np.ndarray, model_rate: float,
                 teacher_rate: float) -> str | None:
        g, theta = self.gate, float(x[1])
        if self.teacher.returning and theta > g.min_theta and model_rate > g.late_rate:
            return "late: the teacher tilts back, the learner does not"
        if theta > self.teacher.theta_pour + g.over:
            return "over: the learner tilts beyond the teacher's pouring tilt"
        if (not self.teacher.returning and theta > g.min_theta and model_rate < g.early_rate
                and teacher_rate > 0.0 and not self._would_return(x, rho)):
            return "early: the learner tilts back, the teacher would pour on"
        return None


def _tail(ex: ExecutionLog, start: int) -> ExecutionLog:
    return ExecutionLog(t=ex.t[start:], xi=ex.xi[start:], rho=ex.rho[start:],
                        xi_dot=ex.xi_dot[start:])


def _learner_demo(d: Demo, h_start: float, rho: str) -> Demo:
    """``d`` (full view in R) with the learner's features only, shape (n, k)."""
    R = d.R[:, :1] if rho == "height" else P.learner_rho(d.R[:, 0], h_start, rho,
                                                            theta=d.X[:, 1])
    return Demo(t=d.t, X=d.X, R=R, X_dot=d.X_dot)


def relabel(demos: list[Demo], rho: str) -> list[Demo]:
    """Demos recorded with ρ = (height,) (whole pours, from the first control step on) with the
    features ``rho`` instead (the rise from each demo's first height).
    """
    return [_learner_demo(d, float(d.R[0, 0]), rho) for d in demos]


def _teacher(teacher: Callable[[], PouringTeacher] | None, carry) -> PouringTeacher:
    return PouringTeacher(goal=P.GOAL, carry=carry) if teacher is None else teacher()


def record_demos(teacher: Callable[[], PouringTeacher] | None = None, *, seed: int = 0,
                 sources=P.DEMO_SOURCES, initial=P.DEMO_INITIAL, carry=None,
                 rate: float = 50.0, rho: str = "height") -> list[Demo]:
    """The first demonstrations, as :func:`~taskgames.experiments.pouring.record_demos`, by
    any teacher: ``teacher()`` makes a fresh one (None: ``PouringTeacher(carry=carry)``, the
    same pours as ``pouring.record_demos``). ρ = (height,), shape (n, 1) per demo; with
    ``rho`` the learner's features (:data:`~taskgames.experiments.pouring.RHO_NAMES`).
    """
    if teacher is None:
        return relabel(P.record_demos(sources, initial, seed=seed, rate=rate, carry=carry), rho)
    demos = []
    for i, (n, h0) in enumerate(zip(sources, initial, strict=True)):
        _, task, ex = P.execute_pour(teacher(), initial=h0, source_particles=n, seed=seed + i,
                                     teacher_view=True)
        demos.append(_learner_demo(demo_from_log(ex, rate=rate), float(ex.rho[0][0]), rho))
        log.info("pouring demo %d: final height %.2f", i, task.features(0.0)[0])
    return demos


def corrective_rollout(model, *, source: int, initial: float, seed: int, carry=None,
                       gate: Gate | None = None, duration: float = 12.0, rate: float = 50.0,
                       whole: bool = False, upright: float = 0.1,
                       teacher: Callable[[], PouringTeacher] | None = None,
                       rho: str = "height") -> tuple[Demo | None, dict]:
    """One pour of ``model`` under the teacher's watch; the correction, if the teacher took over.

    Parameters
    ----------
    carry : tuple or None
        The teacher's rule (:class:`~taskgames.players.teachers.PouringTeacher`).
    teacher : callable or None
        Makes the watching teacher (e.g.
        :class:`~taskgames.players.teachers.HeightPouringTeacher`); None:
        ``PouringTeacher(carry=carry)``.
    whole : bool
        Record the whole mixed trajectory, not only the part from the takeover on.
    upright : float
        Drop the correction if the cup is not within this tilt (rad) of upright at the end.
    rho : str
        The learner's features (:data:`~taskgames.experiments.pouring.RHO_NAMES`), for the
        model and the correction; the rise is from the pour's first height, not the takeover's.

    Returns
    -------
    demo : Demo or None
        The teacher's part (or the whole pour) at ``rate`` Hz with ρ = (height,), shape
        (n, 1); None when the teacher never took over (or could not bring the cup upright).
    info : dict
        source, initial, final height, takeover time (s) and reason, θ and height there.
    """
    policy = TakeoverPolicy(model, _teacher(teacher, carry), gate or Gate(), rho_mode=rho)
    scene, _, ex = P.execute_pour(policy, initial=initial, source_particles=source, seed=seed,
                                  teacher_view=True, duration=duration)
    P._settle(scene, 1.0)
    info = {"source": source, "initial": initial,
            "final": float(scene.extras["height"].read(scene.data)),
            "reason": policy.reason, "t_takeover": None}
    k = policy.takeover
    if k is None or len(ex.t) - k < 3:
        return None, info
    info.update(t_takeover=float(ex.t[k]), theta=float(ex.xi[k][1]), height=float(ex.rho[k][0]),
                theta_end=float(ex.xi[-1][1]))
    if abs(info["theta_end"]) > upright:
        # The teacher too was stuck (taken over past its own range, its rule never fired and
        # the cup still tilted at the end): no way out to show, and a demo that ends tilted
        # would move the attractor (the mean of the demos' last states).
        log.info("correction dropped: the pour ended at θ=%.2f", info["theta_end"])
        info["dropped"] = True
        return None, info
    d = demo_from_log(ex if whole else _tail(ex, k), rate=rate)
    return _learner_demo(d, float(ex.rho[0][0]), rho), info


def corrections(demos: list[Demo], *, seed: int = 0, rounds: int = 2,
                settings=TRAIN_SETTINGS, carry=None, gate: Gate | None = None,
                whole: bool = False, n_components=3,
                teacher: Callable[[], PouringTeacher] | None = None,
                scene_seeds: int = 1, rho: str = "height") -> tuple[list[Demo], list[dict]]:
    """HG-DAgger rounds: fit, pour on ``settings`` under the teacher's watch, add, refit.

    ``scene_seeds``: rollouts per setting and round, each with other particle jitter (scene
    seeds ``seed + 3 + j + 100 q``, q < ``scene_seeds``; the first is the one-seed protocol's).
    ``rho``: the learner's features, those of ``demos`` too (:func:`corrective_rollout`).

    Returns the demonstrations with every correction added, and one info dict per rollout
    (:func:`corrective_rollout`, with its ``round``).
    """
    demos, infos = list(demos), []
    for r in range(rounds):
        ext, _ = P.fit_models(demos, n_components=n_components, seed=seed, rho=rho)
        added = []
        for q in range(scene_seeds):
            for j, (n, h0) in enumerate(settings):
                d, info = corrective_rollout(ext, source=n, initial=h0,
                                             seed=seed + 3 + j + 100 * q, carry=carry,
                                             gate=gate, whole=whole, teacher=teacher,
                                             rho=rho)
                info["round"] = r
                infos.append(info)
                log.info("round %d, %d particles from %.0f%%: %s", r, n, 100 * h0, info)
                if d is not None:
                    added.append(d)
        demos += added
        if not added:  # the teacher never had to step in: nothing more to learn
            break
    return demos, infos


def run(*, seed: int = 0, rounds: int = 2, settings=TRAIN_SETTINGS, carry=None,
        demo_carry=None, gate: Gate | None = None, whole: bool = False, n_components=3,
        initial_heights=P.INITIAL_HEIGHTS, geo: bool = True, demos: list[Demo] | None = None,
        teacher: Callable[[], PouringTeacher] | None = None, scene_seeds: int = 1,
        rho: str = "height") -> dict:
    """Table I after corrective demonstrations; {"demos", "infos", "ext": [...], "geo": [...]}.

    ``demo_carry``: the teacher's rule for the three first demonstrations, ``carry`` for the
    corrections. ``demos``: the first demonstrations, if already recorded (else
    :func:`record_demos` at ``seed``). ``geo``: also pour GeoGMM. ``teacher``: makes the
    teacher for the demonstrations and the corrections both (then ``carry`` and
    ``demo_carry`` are unused), e.g. :class:`~taskgames.players.teachers.HeightPouringTeacher`.
    ``scene_seeds``: :func:`corrections`. ``rho``: what the learners see, in the demos, the
    corrections and the final pours (:data:`~taskgames.experiments.pouring.RHO_NAMES`;
    ``demos`` must hold those features, e.g. :func:`relabel`).
    """
    if demos is None:
        demos = record_demos(teacher, seed=seed, carry=demo_carry, rho=rho)
    all_demos, infos = corrections(demos, seed=seed, rounds=rounds, settings=settings,
                                   carry=carry, gate=gate, whole=whole,
                                   n_components=n_components, teacher=teacher,
                                   scene_seeds=scene_seeds, rho=rho)
    ext, geo_model = P.fit_models(all_demos, n_components=n_components, seed=seed, rho=rho)
    out = {"demos": all_demos, "infos": infos, "ext": [], "geo": []}
    for h0 in initial_heights:
        out["ext"].append(P.run_pour(ext, initial=h0, seed=seed, rho=rho))
        if geo:
            out["geo"].append(P.run_pour(geo_model, initial=h0, seed=seed))
    log.info("seed %d: ExtGMM %s, GeoGMM %s", seed, [r.final for r in out["ext"]],
             [r.final for r in out["geo"]])
    return out
