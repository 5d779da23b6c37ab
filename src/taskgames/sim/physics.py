"""Physics settings shared by every scene, with the measurements behind them.

Particle piles make MuJoCo's default Newton solver spend almost all of a step in constraint
solving; CG with a capped iteration count gives the same pour many times faster. Stiffer
contacts (``solref`` 5 ms) keep 5 mm particles from sinking into surfaces. Particle–particle
contacts are frictionless (``condim=1`` on particles); surfaces have ``condim=3`` and MuJoCo takes
the larger of the pair, so particles still roll and slide on walls and plates.
"""

from __future__ import annotations

import mujoco

TIMESTEP = 0.001
"""The paper's 1 kHz physics (and hand controller) rate, in seconds."""

SOLREF = (0.005, 1.0)
SURFACE_FRICTION = (0.4, 0.005, 0.0001)
"""0.8 strands particles on a tilted wall; 0.4 lets the mix run off."""

TABLE_TOP = 0.75
"""World height of the table top (m)."""


def configure(spec: mujoco.MjSpec, *, timestep: float = TIMESTEP) -> None:
    """Set the solver and contact options every taskgames scene uses."""
    opt = spec.option
    opt.timestep = timestep
    opt.solver = mujoco.mjtSolver.mjSOL_CG
    opt.iterations = 20
    opt.ls_iterations = 10
    opt.tolerance = 1e-5
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.visual.quality.offsamples = 0
    spec.visual.quality.shadowsize = 0
    spec.visual.quality.numslices = 8
    spec.visual.quality.numstacks = 4
    spec.visual.global_.offwidth = 640
    spec.visual.global_.offheight = 480


def surface_geom(body: mujoco.MjsBody, **kwargs) -> mujoco.MjsGeom:
    """A geom of a solid surface (table, walls, plate): friction 0.4, condim 3, stiff contact."""
    kwargs.setdefault("friction", SURFACE_FRICTION)
    kwargs.setdefault("condim", 3)
    kwargs.setdefault("solref", SOLREF)
    return body.add_geom(**kwargs)
