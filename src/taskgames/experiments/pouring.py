"""Pouring into a cup (paper Sec. IV-C, Table I, Fig. 3): ExtGMM vs GeoGMM from three fill levels.

State ξ = (s, θ): s is the source cup's lip position along the pouring direction relative to the
target cup's axis (in cm, so that SEDS's ‖ξ − ξ*‖ is dominated by the lip's progress and the
tilt may rise and fall on the way) and θ the tilt of the source cup (rad), both in the target
cup's frame;
the feature ρ is the liquid height in the target cup as a fraction of its height. The teacher
fills the cup to 80 % three times (with 140/150/160 particles in the source cup, so the pour
rate and thus the moment to tilt back differ); it tilts back at a fixed sensed height
(``goal − lead``), or, with ``carry=CARRY``, when the height plus what will still arrive (the
stream in the air and what the return tips over, which the teacher sees) reaches the goal. The
demonstrations record ρ only. Both models learn from the same demonstrations; GeoGMM sees only
ξ. (The ``carry`` teacher's pours end at 76.5–82.5 % from every start, the fixed-height one's at
76.5–90.7 %, but the models learn a worse stopping rule from the former: docs/learning.md.)

As in the paper (which trains all its GMMs with the SEDS library), both models are stable
mixtures: GeoGMM is :class:`~taskgames.learn.seds.SEDS` on ξ and ExtGMM is
:class:`~taskgames.learn.stable_ext.StableExtGMM` on (ξ, ρ). The unconstrained GMR variants
(``learn.ds``) diverge or stall on these small demonstration sets (see docs/robot.md).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from taskgames.control.loop import Task, execute
from taskgames.control.taskspace import TaskSpaceController, orientation_error
from taskgames.experiments.common import (
    Demo,
    demo_from_log,
    output_dir,
    print_table,
    select_components,
    stack,
)
from taskgames.learn.seds import SEDS
from taskgames.learn.stable_ext import StableExtGMM
from taskgames.players.teachers import HeightPouringTeacher, PouringTeacher
from taskgames.sim.physics import TABLE_TOP
from taskgames.sim.scenes import (
    PARTICLE_RADIUS,
    POUR_HAND_R,
    RobotScene,
    pour_lip_position,
    pouring_scene,
    rot_x,
)

log = logging.getLogger(__name__)

GOAL = 0.8
INITIAL_HEIGHTS = (0.0, 0.1, 0.4)
PAPER_TABLE_I = {0.0: ("81.02%", "79.58%"), 0.1: ("82.84%", "92.66%"), 0.4: ("78.30%", "Overflow")}
DEMO_SOURCES = (140, 150, 160)
DEMO_INITIAL = (0.0, 0.0, 0.3)
TEST_SOURCE = 150
S_SCALE = 100.0
"""ξ's s is in cm."""
START = (-3.5, 0.0)
MAX_SPEED = np.array([12.0, 3.0])
"""Safety clamp on the commanded (ṡ, θ̇)."""
CARRY = (0.179, 0.102, 1.447)
"""What still lands in the target after the teacher decides to tilt back,
``a + b · left + c · stream`` (height fractions; ``left`` and ``stream`` are the source cup's
content and the particles in the air, in the target cup's height fractions). Least squares over
14 teacher pours that tilted back at a fixed height (0.44, 0.525, 0.61) from the five (source,
initial) pairs of the demonstrations and the test: residuals rms 0.012, at most 0.023 (with
``left`` alone rms 0.021; docs/learning.md, issue 19)."""
RHO_NAMES = {"height": ("height",), "rise": ("rise",), "height_rise": ("height", "rise"),
             "forecast": ("forecast",), "height_forecast": ("height", "forecast"),
             "forecast_tilt": ("forecast_tilt",)}
"""What the learned models may see (``rho=`` of :class:`PouringTask`, :func:`run_pour` and
:func:`fit_models`): the height, the rise since the start of the pour (height − the height at
the pour's first control step: what has been poured so far, which the robot senses from the
target cup alone), the forecast (the height the target would end at if the cup turned back
now: height + what still lands, from the rise and the tilt by the calibration of
:class:`~taskgames.players.teachers.HeightPouringTeacher`), or two of them. "height" is the
paper's (and the default)."""

_FORECAST = {"forecast": HeightPouringTeacher(),
             "forecast_tilt": HeightPouringTeacher(tilt_cap=True)}
"""The calibrations the forecasts use (nothing of a pour is kept); ``forecast_tilt`` also caps
what still lands by the tilt once the stream runs."""


def learner_rho(height, h_start: float, rho: str = "height", theta=None) -> np.ndarray:
    """The learner's features from the sensed height(s) and the height at the pour's start.

    Parameters
    ----------
    height : float or array_like, shape (n,)
        Height fraction(s) over the pour.
    h_start : float
        The height at the pour's first control step (the same reading in demonstrations,
        corrections and the robot's own pours).
    rho : str
        A key of :data:`RHO_NAMES`.
    theta : float or array_like, shape (n,), optional
        The tilt(s) (rad) at the same steps; needed for the forecast.

    Returns
    -------
    ndarray, shape (k,) for a scalar height, (n, k) for a series; k = len(RHO_NAMES[rho]).
    """
    if rho not in RHO_NAMES:
        raise ValueError(f"rho must be one of {sorted(RHO_NAMES)}, got {rho!r}")
    h = np.asarray(height, dtype=float)
    cols = {"height": h, "rise": h - float(h_start)}
    for name in set(RHO_NAMES[rho]) & set(_FORECAST):
        if theta is None:
            raise ValueError(f"rho={rho!r} needs the tilt: pass theta=")
        cols[name] = h + _FORECAST[name].still_after(cols["rise"], theta)
    return np.stack([cols[name] for name in RHO_NAMES[rho]], axis=-1)


class PouringTask(Task):
    """ξ = (s, θ) of the source cup's lip in the target cup's frame; ρ = (height,).

    ``teacher_view``: ρ = (height, left, stream): also what is left in the source cup and the
    stream in the air (in the target cup's height fractions), which the teacher sees and the
    learned models do not. ``rho``: the learner's features without ``teacher_view``
    (:data:`RHO_NAMES`; the rise is measured from the first reading, at the pour's first
    control step).
    """

    def __init__(self, scene: RobotScene, *, teacher_view: bool = False,
                 rho: str = "height") -> None:
        if rho not in RHO_NAMES:
            raise ValueError(f"rho must be one of {sorted(RHO_NAMES)}, got {rho!r}")
        self.rho = rho
        self.h_start: float | None = None
        self.heights: list[float] = []
        """The height read at each call of :meth:`features` (what ``forecast`` hides)."""
        self.scene = scene
        self.data = scene.data
        self.lip = scene.extras["lip_site"]
        self.height = scene.extras["height"]
        self.liquid = scene.extras["liquid"]
        self.cup_body = scene.extras["source_body"]
        self.hold = pour_lip_position(0.0)
        self.s_ref: float | None = None
        self.teacher_view = teacher_view
        self.source = scene.extras["source_height"]

    def observe(self, t: float) -> np.ndarray:
        """ξ at time ``t``, shape (2,).

        s, the lip's position across the target cup's mouth (cm), and the tilt θ (rad).
        """
        d = self.data
        lip = d.site_xpos[self.lip]
        axis = d.xmat[self.cup_body].reshape(3, 3)[:, 2]
        return np.array([-(lip[1] - self.hold[1]) * S_SCALE, math.atan2(-axis[1], axis[2])])

    def features(self, t: float) -> np.ndarray:
        """ρ at time ``t``, shape (1,): the level from the task's sensor (height fraction)
        (with ``rho``, shape (k,): :func:`learner_rho`).

        With ``teacher_view``, shape (2,): the level and the source cup's content.
        """
        h = self.height.read(self.data)
        if self.h_start is None:
            self.h_start = h
        self.heights.append(h)
        if not self.teacher_view:
            if self.rho == "height":
                return np.array([h])
            return learner_rho(h, self.h_start, self.rho, theta=self.observe(t)[1])
        in_target, in_source = self.height.inside(self.data), self.source.inside(self.data)
        # In the air: in neither cup and above the table (a spilled particle lies on it).
        above = self.data.xpos[self.liquid.body_ids, 2] > TABLE_TOP + 2.5 * PARTICLE_RADIUS
        stream = int((~in_target & ~in_source & above).sum())
        return np.array([h, int(in_source.sum()) * self.height.per_particle,
                         stream * self.height.per_particle])

    def apply(self, xi, xi_dot, controller: TaskSpaceController, dt: float) -> None:
        """Track the integrated ṡ and tilt with θ̇, holding the lip's height and the other axes."""
        lip = self.data.site_xpos[self.lip]
        _, R = self.scene.arm.ee_pose()
        # The servos lag a little while the cup turns, which drags the lip; tracking the
        # integrated ṡ keeps s moving at the commanded rate.
        self.s_ref = xi[0] if self.s_ref is None else self.s_ref + xi_dot[0] * dt
        s_dot = (xi_dot[0] + 5.0 * (self.s_ref - xi[0])) / S_SCALE
        v = np.array([4.0 * (self.hold[0] - lip[0]), -s_dot, 4.0 * (self.hold[2] - lip[2])])
        w = np.array([xi_dot[1], 0.0, 0.0]) + 4.0 * orientation_error(R, rot_x(xi[1]) @ POUR_HAND_R)
        controller.step(np.concatenate([v, w]), dt)

    def before_physics(self, t: float) -> None:
        """Apply the liquid's viscosity damping."""
        self.liquid.apply_viscosity(self.data)


@dataclass
class PourResult:
    """One pour (:func:`run_pour`).

    Attributes
    ----------
    initial, final : float
        The target cup's height before and after the pour (fractions; 1.0 = brim).
    overflow : bool
        Whether the final height reached the brim (1.0).
    spilled : int
        Particles that landed on neither cup.
    t, height, theta, s : ndarray, shape (n,)
        Per control step: time (s), ρ, tilt (rad) and s (cm).
    """

    initial: float
    final: float
    overflow: bool
    spilled: int
    t: np.ndarray
    height: np.ndarray
    theta: np.ndarray
    s: np.ndarray


def _settle(scene: RobotScene, seconds: float = 0.6) -> None:
    import mujoco

    for _ in range(int(seconds / scene.model.opt.timestep)):
        scene.extras["liquid"].apply_viscosity(scene.data)
        mujoco.mj_step(scene.model, scene.data)


def execute_pour(policy, *, initial: float, source_particles: int, seed: int,
                 teacher_view: bool = False, duration: float = 12.0, rho: str = "height"):
    """The pouring scene from ``initial`` height, settled, and ``policy`` driving the arm for
    ``duration`` s; returns (scene, task, execution log). The liquid still in flight has not
    landed yet (settle the scene again before reading the final height). ``rho``:
    :class:`PouringTask`.
    """
    scene = pouring_scene(initial_fill=initial, source_particles=source_particles, seed=seed,
                          start=(START[0] / S_SCALE, START[1]))
    _settle(scene)
    task = PouringTask(scene, teacher_view=teacher_view, rho=rho)
    ctl = TaskSpaceController(scene.arm, site_id=task.lip)
    ex = execute(scene.model, scene.data, ctl, task, policy, duration=duration,
                 control_dt=scene.model.opt.timestep, max_speed=MAX_SPEED)
    return scene, task, ex


def run_pour(policy, *, initial: float, source_particles: int = TEST_SOURCE,
             duration: float = 12.0, seed: int = 0, teacher_view: bool = False,
             rho: str = "height") -> PourResult:
    """One pour from ``initial`` height with ``policy`` (a teacher or a learned model).

    ``teacher_view``: the policy also sees the source cup's content (:class:`PouringTask`).
    ``rho``: the features the policy sees (:data:`RHO_NAMES`); ``height`` stays the height.
    """
    scene, task, ex = execute_pour(policy, initial=initial, source_particles=source_particles,
                                   seed=seed, teacher_view=teacher_view, duration=duration,
                                   rho=rho)
    _settle(scene, 1.0)  # let the liquid in flight land
    h = scene.extras["height"]
    final = h.read(scene.data)
    # Particles neither in the target nor in the source cup ended on the table: spilled.
    in_any = h.inside(scene.data) | scene.extras["source_height"].inside(scene.data)
    spilled = int((~in_any).sum())
    a = ex.arrays()
    height = a["rho"][:, 0]
    if RHO_NAMES[rho][0] != "height" and not teacher_view:  # the log holds other features
        height = np.asarray(task.heights[:height.size])
    return PourResult(initial=initial, final=final, overflow=final >= 1.0,
                      spilled=spilled, t=a["t"], height=height, theta=a["xi"][:, 1],
                      s=a["xi"][:, 0])


def record_demos(sources=DEMO_SOURCES, initial=DEMO_INITIAL, *, seed: int = 0,
                 rate: float = 50.0, carry=None) -> list[Demo]:
    """The teacher's demonstrations: fill the cup to 80 % once per (source amount, initial).

    ``carry``: None for the fixed-height teacher, or :data:`CARRY` for the teacher that counts
    what will still arrive (it sees the source cup and the stream); the demos keep ρ = (height,).
    """
    demos = []
    for i, (n, h0) in enumerate(zip(sources, initial, strict=True)):
        teacher = PouringTeacher(goal=GOAL, carry=carry)
        _, task, ex = execute_pour(teacher, initial=h0, source_particles=n, seed=seed + i,
                                   teacher_view=True)
        d = demo_from_log(ex, rate=rate)
        demos.append(Demo(t=d.t, X=d.X, R=d.R[:, :1], X_dot=d.X_dot))
        log.info("pouring demo %d: final height %.2f", i, task.features(0.0)[0])
    return demos


def fit_models(demos: list[Demo], *, n_components=3, seed: int = 0, rho: str = "height"):
    """ExtGMM (StableExtGMM on ξ, ρ) and GeoGMM (SEDS on ξ) from the same demonstrations.

    ``n_components``: an int, or candidates from which each model keeps the one whose open-loop
    rollouts best reproduce the demonstrations (:func:`select_components`). ``rho``: what the
    demos' R holds (:data:`RHO_NAMES`), for the feature names.
    """
    X, X_dot, _ = stack(demos)
    R = [d.R for d in demos]
    cands = (n_components,) if isinstance(n_components, int) else tuple(n_components)

    def make_ext(k):
        return StableExtGMM(n_components=k, random_state=seed).fit(
            X, X_dot, features=R, feature_names=list(RHO_NAMES[rho]))

    def make_geo(k):
        return SEDS(n_components=k, random_state=seed).fit(X, X_dot)

    ext, _, _ = select_components(make_ext, demos, cands)
    geo, _, _ = select_components(make_geo, demos, cands)
    return ext, geo


def run(*, seed: int = 0, out=None, initial_heights=INITIAL_HEIGHTS, demo_sources=DEMO_SOURCES,
        plot: bool = True, carry=None) -> dict:
    """The whole experiment; returns {"demos", "ext": [PourResult], "geo": [PourResult]}.

    ``carry``: the teacher's rule (:func:`record_demos`).
    """
    demos = record_demos(demo_sources, seed=seed, carry=carry)
    ext, geo = fit_models(demos, seed=seed)
    results = {"demos": demos, "ext": [], "geo": []}
    for h0 in initial_heights:
        results["ext"].append(run_pour(ext, initial=h0, seed=seed))
        results["geo"].append(run_pour(geo, initial=h0, seed=seed))
    rows = []
    for e, g in zip(results["ext"], results["geo"], strict=True):
        paper = PAPER_TABLE_I.get(e.initial, ("–", "–"))
        rows.append([f"{GOAL:.0%}", f"{e.initial:.0%}", _fmt(e), paper[0], _fmt(g), paper[1]])
    print_table("Pouring (Table I): final liquid height",
                ["Goal", "Initial", "ExtGMM (ours)", "ExtGMM (paper)", "GeoGMM (ours)",
                 "GeoGMM (paper)"], rows)
    if plot:
        path = output_dir(out, "pouring")
        _plot(results, path / "pouring.png")
        results["plot"] = path / "pouring.png"
    return results


def _fmt(r: PourResult) -> str:
    return f"Overflow ({r.final:.0%}, {r.spilled} spilled)" if r.overflow else f"{r.final:.2%}"


def _plot(results: dict, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for ax, key, title in ((axes[0], "geo", "Geometric model (GeoGMM)"),
                           (axes[1], "ext", "Extended model (ExtGMM)")):
        for r in results[key]:
            ax.plot(r.t, 100 * r.height, label=f"initial {r.initial:.0%}")
        ax.axhline(100 * GOAL, ls="--", c="k", lw=0.8, label="learned height (80 %)")
        ax.axhline(100, ls=":", c="r", lw=0.8, label="brim")
        ax.set_title(title)
        ax.set_ylabel("liquid height (%)")
        ax.legend(fontsize=7)
    axes[1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
