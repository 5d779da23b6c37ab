"""Pancake mix as small spherical particles, with the paper's viscosity model.

Viscosity (Kunze et al., IV-A): at every physics step each particle's angular velocity is
multiplied by ``1 - 0.05 * d`` for damping level ``d`` in 1..8.

Extra damping, and why: our particle–particle contacts are frictionless (``condim=1``; this
roughly doubles the speed of a pile), so a particle's spin couples to the flow only where it
touches a wall or the plate. The paper's angular damping alone therefore changes how far
particles roll on the maker but hardly how the mix runs out of a container. We add a linear
drag on the particles, ``v *= 1 - LINEAR_DRAG * d`` per step, so a thicker mix also leaves the
container and spreads more slowly, as batter does. ``LINEAR_DRAG * 8`` is 2 % per
millisecond: a time constant of 50 ms at the thickest level, 0.4 s at the runniest.

Splash: a runny mix splashes where it lands, batter much less. A particle's rebound
(coefficient of restitution) falls linearly from ``SPLASH_RESTITUTION[0]`` at level 1 to
``SPLASH_RESTITUTION[1]`` at level 8; it is set through the contact damping ratio ζ of the
particles (e = exp(-πζ/√(1-ζ²)) for MuJoCo's spring-damper contact), and their ``solmix`` makes
their value dominate contacts with surfaces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from taskgames.sim.physics import SOLREF

ANGULAR_DAMPING = 0.05
LINEAR_DRAG = 0.0025
SPLASH_RESTITUTION = (0.65, 0.3)
VISCOSITY_LEVELS = range(1, 9)


def check_viscosity(level: int) -> int:
    """Validate a damping (viscosity) level; returns it as int."""
    if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or level not in (
        VISCOSITY_LEVELS
    ):
        raise ValueError(f"viscosity level must be an integer 1..8, got {level!r}")
    return int(level)


def particle_name(i: int) -> str:
    """Body name of particle ``i`` (``particle_007``); the same name in model, store and KB."""
    return f"particle_{i:03d}"


@dataclass
class Liquid:
    """``n`` particles of pancake mix.

    Parameters
    ----------
    n : int
        Number of particles.
    radius : float
        Particle radius (m).
    viscosity : int
        Damping level 1 (runny) .. 8 (thick).
    density : float
        kg/m³ of a particle (batter is a little denser than water).
    """

    n: int
    radius: float = 0.005
    viscosity: int = 1
    density: float = 1100.0
    name: str = "mix"

    def __post_init__(self) -> None:
        check_viscosity(self.viscosity)
        if self.n < 1:
            raise ValueError(f"particle count must be >= 1, got {self.n!r}")
        self._qvel_slice: slice | None = None

    @property
    def damping_ratio(self) -> float:
        """Contact damping ratio of the particles at this viscosity level (splash model)."""
        hi, lo = SPLASH_RESTITUTION
        e = hi + (lo - hi) * (self.viscosity - 1) / 7
        return -math.log(e) / math.sqrt(math.pi**2 + math.log(e) ** 2)

    @property
    def names(self) -> list[str]:
        """Body names of the ``n`` particles, in order."""
        return [particle_name(i) for i in range(self.n)]

    def add_to(self, parent: mujoco.MjsBody, positions: np.ndarray) -> None:
        """Add the particles as free bodies at ``positions``, shape (n, 3), world frame."""
        positions = np.asarray(positions, dtype=float)
        if positions.shape != (self.n, 3):
            raise ValueError(f"need positions of shape ({self.n}, 3), got {positions.shape}")
        for i, p in enumerate(positions):
            body = parent.add_body(name=particle_name(i), pos=p.tolist())
            body.add_freejoint(name=f"{particle_name(i)}_free")
            body.add_geom(
                name=f"{particle_name(i)}_geom",
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[self.radius, 0, 0],
                density=self.density,
                condim=1,
                solref=[SOLREF[0], self.damping_ratio],
                solmix=100.0,
                rgba=[0.93, 0.78, 0.45, 1.0],
            )

    def bind(self, model: mujoco.MjModel) -> None:
        """Find the particles' velocity block in a compiled model (they are contiguous)."""
        adr = np.array(
            [model.jnt_dofadr[model.joint(f"{n}_free").id] for n in self.names], dtype=int
        )
        if not np.all(np.diff(adr) == 6):
            raise RuntimeError("particle joints are not contiguous; add them in one block")
        self._qvel_slice = slice(int(adr[0]), int(adr[-1]) + 6)
        self.body_ids = np.array([model.body(n).id for n in self.names], dtype=int)
        ids = self.body_ids
        # The particles are added in one block, so their bodies are a range: a slice copies
        # their rows at a fraction of a gather's cost.
        self._rows = (slice(int(ids[0]), int(ids[-1]) + 1)
                      if np.array_equal(ids, np.arange(ids[0], ids[0] + ids.size)) else ids)
        # The factors per velocity component, (n, 6): one in-place multiply per step gives the
        # same products as scaling the linear and angular parts apart, at a fifth of the cost.
        self._factor = np.empty((self.n, 6))
        self._factor[:, :3] = 1.0 - LINEAR_DRAG * self.viscosity
        self._factor[:, 3:] = 1.0 - ANGULAR_DAMPING * self.viscosity
        self._data: mujoco.MjData | None = None

    def apply_viscosity(self, data: mujoco.MjData) -> None:
        """Damp the particles' velocities for one step (call after every ``mj_step``)."""
        if data is not self._data:
            # A view into MjData's own buffer, which lives as long as ``data``.
            self._v = data.qvel[self._qvel_slice].reshape(self.n, 6)
            self._data = data
        np.multiply(self._v, self._factor, out=self._v)

    def positions(self, data: mujoco.MjData) -> np.ndarray:
        """World positions of the particles, shape (n, 3) (a copy)."""
        return data.xpos[self._rows].copy()
