"""The kitchen scene: table, pancake maker, one container with pancake mix, and the hand.

Built in Python with ``mujoco.MjSpec``. Object (top-level body) names are the vocabulary of the
whole tool chain: ``table``, ``pancake_maker``, ``mug`` or ``bottle``, ``hand``, and the
particles ``particle_000`` … which are part of the liquid ``mix``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numba
import numpy as np

from taskgames.sim.containers import CONTAINERS, Container
from taskgames.sim.hand import Hand, HandCommand
from taskgames.sim.liquid import Liquid
from taskgames.sim.physics import TABLE_TOP, TIMESTEP, configure, surface_geom

_BOX = mujoco.mjtGeom.mjGEOM_BOX
_CYL = mujoco.mjtGeom.mjGEOM_CYLINDER

MAKER_POS = np.array([0.0, 0.05, TABLE_TOP])
"""Where the pancake maker stands (its base centre)."""
CONTAINER_POS = np.array([-0.22, -0.12, TABLE_TOP])
"""Where the container starts and should be put back."""
HAND_START = np.array([-0.22, -0.30, TABLE_TOP + 0.25])


def add_room(spec: mujoco.MjSpec) -> mujoco.MjsBody:
    """Light, floor and the table (top at ``TABLE_TOP``) of every kitchen; returns the world."""
    world = spec.worldbody
    world.add_light(name="sun", pos=[0, -0.4, 2.2], dir=[0, 0.2, -1], diffuse=[0.8] * 3)
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1],
                   rgba=[0.55, 0.5, 0.45, 1], condim=3)
    table = world.add_body(name="table", pos=[0, 0, TABLE_TOP - 0.02])
    surface_geom(table, name="table_top", type=_BOX, size=[0.6, 0.45, 0.02],
                 rgba=[0.72, 0.55, 0.38, 1])
    for i, (x, y) in enumerate([(0.55, 0.4), (-0.55, 0.4), (0.55, -0.4), (-0.55, -0.4)]):
        table.add_geom(name=f"table_leg{i}", type=_BOX, size=[0.03, 0.03, 0.36],
                       pos=[x, y, -0.38], rgba=[0.5, 0.38, 0.26, 1])
    return world


class SimulationError(RuntimeError):
    """The physics went unstable; the state is no longer meaningful."""


@dataclass(frozen=True)
class Maker:
    """The pancake maker: a flat round plate on a base, with a low rim."""

    plate_radius: float = 0.085
    plate_top: float = 0.025
    rim_height: float = 0.008

    def geometry(self) -> dict:
        """The meta.json geometry entry of the maker: plate radius, plate top and rim height (m)."""
        return {
            "type": "surface",
            "plate": {"radius": self.plate_radius, "top": self.plate_top,
                      "rim_height": self.rim_height},
        }

    def add_to(self, parent: mujoco.MjsBody, pos) -> None:
        """Add the maker (plate and a rim of ``n`` boxes around it) to ``parent`` at ``pos``."""
        body = parent.add_body(name="pancake_maker", pos=list(pos))
        dark = [0.15, 0.15, 0.17, 1.0]
        surface_geom(body, name="maker_plate", type=_CYL,
                     size=[self.plate_radius + 0.01, self.plate_top / 2, 0],
                     pos=[0, 0, self.plate_top / 2], rgba=dark)
        n, t = 24, 0.004
        r = self.plate_radius + t / 2
        half_w = (self.plate_radius + t) * math.tan(math.pi / n) + 1e-4
        for i in range(n):
            a = 2 * math.pi * i / n
            surface_geom(body, name=f"maker_rim{i}", type=_BOX,
                         size=[t / 2, half_w, self.rim_height / 2],
                         pos=[r * math.cos(a), r * math.sin(a),
                              self.plate_top + self.rim_height / 2],
                         quat=[math.cos(a / 2), 0, 0, math.sin(a / 2)], rgba=dark)


class Kitchen:
    """One compiled kitchen: build it for a condition, then step it.

    Parameters
    ----------
    container : {"mug", "bottle"}
    n_particles : int
        Particles of mix in the container.
    viscosity : int
        Damping level 1..8 (see ``taskgames.sim.liquid``).
    rng : numpy.random.Generator
        Source of the small jitter in the particles' start positions.
    particle_radius : float
    timestep : float
        Physics step (s); the paper's 1 ms by default.

    Attributes
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
    hand : Hand
    liquid : Liquid
    container : Container
    """

    def __init__(
        self,
        *,
        container: str = "mug",
        n_particles: int = 100,
        viscosity: int = 1,
        rng: np.random.Generator,
        particle_radius: float = 0.005,
        timestep: float = TIMESTEP,
    ) -> None:
        if container not in CONTAINERS:
            raise ValueError(
                f"container must be one of {sorted(CONTAINERS)}, got {container!r}"
            )
        self.container: Container = CONTAINERS[container]
        self.maker = Maker()
        self.liquid = Liquid(n=n_particles, radius=particle_radius, viscosity=viscosity)
        self.hand = Hand(finger_open=self.container.outer_radius + 0.025,
                         reach=self.container.outer_radius + 0.014)
        self.spec = self._build(rng, timestep)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        self.liquid.bind(self.model)
        self.hand.bind(self.model)
        self._container_body = self.model.body(self.container.name).id
        w = mujoco.mjtWarning
        self._bad = [self.data.warning[k] for k in (w.mjWARN_BADQPOS, w.mjWARN_BADQVEL,
                                                     w.mjWARN_BADQACC)]
        mujoco.mj_forward(self.model, self.data)

    def _build(self, rng: np.random.Generator, timestep: float) -> mujoco.MjSpec:
        spec = mujoco.MjSpec()
        spec.modelname = "kitchen"
        configure(spec, timestep=timestep)
        world = add_room(spec)
        self.maker.add_to(world, MAKER_POS)
        self.container.add_to(world, pos=CONTAINER_POS)
        local = self.container.fill_positions(self.liquid.n, self.liquid.radius, rng)
        self.liquid.add_to(world, local + CONTAINER_POS)
        self.hand.add_to(spec, pos=HAND_START)
        self.hand.add_weld(spec, self.container.name)
        world.add_camera(name="overview", pos=[0.55, -0.75, 1.3],
                         xyaxes=[0.8, 0.6, 0, -0.3, 0.4, 0.87])
        return spec

    # --- names and meta -------------------------------------------------------------------
    @property
    def object_names(self) -> list[str]:
        """Names of all objects of the scene: furniture, container, hand and every particle."""
        return ["table", "pancake_maker", self.container.name, "hand", *self.liquid.names]

    def objects_meta(self) -> dict:
        """meta.json["objects"]: type and geometry of every object (schema.OBJECT_GEOMETRY)."""
        objs: dict[str, dict] = {
            "table": {"type": "furniture", "top": TABLE_TOP},
            "pancake_maker": self.maker.geometry(),
            self.container.name: self.container.geometry(),
            "hand": {"type": "hand"},
            self.liquid.name: {"type": "liquid", "members": self.liquid.names,
                               "viscosity": self.liquid.viscosity},
        }
        for n in self.liquid.names:
            objs[n] = {"type": "particle", "part_of": self.liquid.name,
                       "radius": self.liquid.radius}
        return objs

    # --- stepping -------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulation time of the data (s)."""
        return float(self.data.time)

    def step(self, cmd: HandCommand) -> None:
        """One physics step: hand PID, MuJoCo step, viscosity damping.

        Raises ``SimulationError`` when MuJoCo found the state unstable: it then resets the
        data silently, and an episode recorded across that reset would be garbage.
        """
        self.hand.control(self.data, cmd, self.model.opt.timestep)
        mujoco.mj_step(self.model, self.data)
        if any(w.number for w in self._bad):
            raise SimulationError(
                f"the simulation became unstable at t={self.time:.3f} s (NaN or huge "
                "accelerations); the trial is void — try another seed or a smaller step"
            )
        self.liquid.apply_viscosity(self.data)

    def settle(self, seconds: float = 0.4) -> None:
        """Let the mix settle in the container with the hand holding still (before recording)."""
        pos, quat = self.hand.pose(self.data)
        cmd = HandCommand(pos=pos, quat=quat, grip=0.0)
        for _ in range(int(round(seconds / self.model.opt.timestep))):
            self.step(cmd)

    def container_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World pose of the container now.

        Returns
        -------
        pos : ndarray, shape (3,)
        quat : ndarray, shape (4,)
            Orientation as a MuJoCo (w, x, y, z) quaternion. Both are copies.
        """
        b = self._container_body
        return self.data.xpos[b].copy(), self.data.xquat[b].copy()

    def particle_counts(self, container_pose: tuple[np.ndarray, np.ndarray] | None = None
                        ) -> dict[str, int]:
        """How many particles are on the maker, in the container, and elsewhere (spilled).

        ``container_pose``: :meth:`container_pose` now, where the caller has it already.
        """
        p = self.liquid.positions(self.data)
        pos, quat = self.container_pose() if container_pose is None else container_pose
        return count_particles(p, pos, quat, self.container, self.maker)


def count_particles(positions, c_pos, c_quat, container: Container, maker: Maker) -> dict:
    """Classify particle positions (n, 3): on the maker, in the container, or spilled.

    One compiled loop per call: each particle's offset from the container turned into its
    frame (the rotation matrix from MuJoCo's ``mju_quat2Mat``) and the tests on it. It replaced
    numpy's ``(positions - c_pos) @ R``, whose temporaries and matrix product cost more than the
    tests at every player decision. Its products may differ from BLAS's in the last bit, which
    could change a count only for a particle within ~1e-16 m of a boundary: the counts equal
    the numpy expressions' (``tests/sim/test_count_particles.py``) and recorded trials stay
    bit-identical.
    """
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, np.asarray(c_quat, float))
    positions = np.ascontiguousarray(positions, float)
    inner = container.geometry()["inner"]
    on_m, in_c = _classify(positions, np.asarray(c_pos, float), rot, inner["radius"] + 1e-3,
                           inner["bottom"] - 5e-3, inner["top"] + 2e-3, MAKER_POS,
                           maker.plate_radius + 2e-3, maker.plate_top - 5e-3,
                           maker.plate_top + 0.06)
    return {"on_maker": int(on_m), "in_container": int(in_c),
            "spilled": int(positions.shape[0] - on_m - in_c)}


@numba.njit(cache=True, nogil=True)
def _classify(positions, c_pos, rot, r_in, bottom, top, maker_pos, r_plate, plate_lo,
              plate_hi):  # pragma: no cover - compiled
    """(on the maker, in the container) of particles at ``positions`` (n, 3): inside the
    container's inner cylinder (in its frame: ``(p - c_pos) @ rot.reshape(3, 3)``), or over the
    plate and not inside.
    """
    on_m = 0
    in_c = 0
    for i in range(positions.shape[0]):
        d0 = positions[i, 0] - c_pos[0]
        d1 = positions[i, 1] - c_pos[1]
        d2 = positions[i, 2] - c_pos[2]
        x = d0 * rot[0] + d1 * rot[3] + d2 * rot[6]
        y = d0 * rot[1] + d1 * rot[4] + d2 * rot[7]
        z = d0 * rot[2] + d1 * rot[5] + d2 * rot[8]
        if math.hypot(x, y) <= r_in and z >= bottom and z <= top:
            in_c += 1
            continue
        h = positions[i, 2] - maker_pos[2]
        if (math.hypot(positions[i, 0] - maker_pos[0], positions[i, 1] - maker_pos[1]) <= r_plate
                and h >= plate_lo and h <= plate_hi):
            on_m += 1
    return on_m, in_c
