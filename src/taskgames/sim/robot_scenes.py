"""The three robot scenes of the action-model paper (Sec. IV), built with ``mujoco.MjSpec``.

- :func:`pouring_scene` — the iiwa holds a source cup with liquid particles over a target cup on
  the table (the particles and viscosity are :class:`taskgames.sim.liquid.Liquid`, the cups are
  :class:`taskgames.sim.containers.Container`).
- :func:`drinking_scene` — the iiwa holds a cup with a touch sensor on its rim in front of a head
  (a mocap body with a nose frame and soft lips) that can move.
- :func:`handover_scene` — the iiwa holds an object between its fingers; a person's hand (a mocap
  body) waits to take it (see :mod:`taskgames.sim.person`).

Every scene puts the arm's base on the table edge and returns a :class:`RobotScene` whose fields
are name-resolved handles, so callers never touch raw indices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from taskgames.sim.arm import READY_POSE, Arm, ArmHandle
from taskgames.sim.containers import Container
from taskgames.sim.liquid import Liquid
from taskgames.sim.physics import TABLE_TOP, configure, surface_geom
from taskgames.sim.sensors import LiquidHeight

ROBOT_TIMESTEP = 0.002
"""Physics step of the robot scenes (s): 500 Hz, half the paper's 1 kHz, so that the particle
pours fit the time budget; the arm alone is stable at 1 ms as well."""

SOURCE_CUP = Container(name="source", inner_radius=0.055, height=0.10, mass=0.2,
                       rgba=(0.6, 0.75, 0.95, 1.0))
TARGET_CUP = Container(name="target", inner_radius=0.042, height=0.09, mass=0.4,
                       rgba=(0.9, 0.9, 0.9, 1.0))
PARTICLE_RADIUS = 0.008
"""Pouring particles are 8 mm (the kitchen's are 5 mm) so that a cup holds ~150, not ~600."""


@dataclass
class RobotScene:
    """A compiled robot scene: model, data, the arm and the scene's named extras."""

    model: mujoco.MjModel
    data: mujoco.MjData
    arm: ArmHandle
    extras: dict = field(default_factory=dict)


def _base_spec(timestep: float) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    configure(spec, timestep=timestep)
    spec.option.gravity = [0, 0, -9.81]
    spec.worldbody.add_light(pos=[0.5, 0, 2.5], dir=[0, 0, -1])
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1],
                            rgba=[0.5, 0.5, 0.5, 1])
    table = spec.worldbody.add_body(name="table", pos=[0.6, 0, TABLE_TOP - 0.02])
    surface_geom(table, name="table_top", type=mujoco.mjtGeom.mjGEOM_BOX,
                 size=[0.45, 0.6, 0.02], rgba=[0.7, 0.55, 0.4, 1])
    return spec


def column_positions(n: int, *, inner_radius: float, bottom: float, radius: float,
                     rng: np.random.Generator) -> np.ndarray:
    """``n`` particle centres stacked in a cylinder column from ``bottom`` up, (n, 3).

    The column may rise above a cup's rim: the scene settles before use and the particles sink
    into the cup (a looser grid than ``Container.fill_positions``, which stops at the rim).
    """
    spacing = 2.05 * radius
    r_max = inner_radius - radius - 0.001
    grid = np.arange(-r_max, r_max + 1e-9, spacing)
    xx, yy = np.meshgrid(grid, grid)
    layer = np.column_stack([xx.ravel(), yy.ravel()])
    layer = layer[np.hypot(layer[:, 0], layer[:, 1]) <= r_max]
    n_layers = math.ceil(n / len(layer))
    pts = [np.column_stack([layer, np.full(len(layer), bottom + radius + 0.001 + k * spacing)])
           for k in range(n_layers)]
    out = np.concatenate(pts)[:n]
    out[:, :2] += rng.uniform(-0.02, 0.02, size=(n, 2)) * radius
    return out


def _mount_cup(spec: mujoco.MjSpec, cup: Container, hand: mujoco.MjsBody, *, pos, quat):
    """Build ``cup`` rigidly into the gripper (the fingers hold it; no free joint)."""
    body = cup.add_to(hand, pos=pos, quat=quat)
    spec.delete(body.first_joint())
    return body


# -- pouring -------------------------------------------------------------------------------------
POUR_TARGET_POS = np.array([0.78, -0.10, TABLE_TOP])
POUR_LIP_HEIGHT = 0.11
"""Height of the source cup's lip above the target cup's rim (m)."""
# Gripper axis along world +x with the fingers' axis along world y: the cup hangs upright at the
# TCP and tilting it is a rotation about world x that brings its −y lip down.
POUR_HAND_R = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
SOURCE_LIP = np.array([0.0, -(SOURCE_CUP.inner_radius + SOURCE_CUP.wall), SOURCE_CUP.height])
"""The pouring lip in the source cup's frame (its frame is the world's when it is upright)."""


def rot_x(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def pour_lip_position(s: float) -> np.ndarray:
    """World position of the lip for pouring coordinate ``s`` (m along −y from the cup axis)."""
    return POUR_TARGET_POS + [0.0, -s, TARGET_CUP.height + POUR_LIP_HEIGHT]


def pour_tcp_pose(s: float, theta: float) -> tuple[np.ndarray, np.ndarray]:
    """World TCP pose for the pouring state (s, θ): lip at ``s``, cup tilted by θ (rad)."""
    centre = np.array([0.0, 0.0, SOURCE_CUP.height / 2])
    p = pour_lip_position(s) + rot_x(theta) @ (centre - SOURCE_LIP)
    return p, rot_x(theta) @ POUR_HAND_R


def _soften_contacts(spec: mujoco.MjSpec, timestep: float) -> None:
    """Contact time constants of at least 5 physics steps (stiffer ones blow particle piles up)."""
    for g in spec.geoms:
        if g.solref[0] < 5 * timestep:
            g.solref = [5 * timestep, 1.0]


def pouring_scene(*, initial_fill: float = 0.0, source_particles: int = 160,
                  timestep: float = ROBOT_TIMESTEP, viscosity: int = 1,
                  start: tuple[float, float] = (-0.2, 0.0), seed: int = 0) -> RobotScene:
    """The robot pouring scene with the source cup at pouring state ``start`` = (s, θ).

    Parameters
    ----------
    initial_fill : float
        Liquid already in the target cup, as a height fraction (0 … 0.9).
    source_particles : int
        Particles in the source cup.
    timestep : float
        Physics step (s).
    viscosity : int
        Damping level 1..8 of :class:`~taskgames.sim.liquid.Liquid`.
    seed : int
        Jitter of the initial particle stacks.

    Returns
    -------
    RobotScene
        extras: ``liquid`` (Liquid), ``height`` (LiquidHeight of the target cup),
        ``source_height`` (LiquidHeight of the source cup), ``target_body``.
    """
    if not 0.0 <= initial_fill <= 0.9:
        raise ValueError(f"initial_fill must be a height fraction in 0..0.9, got {initial_fill!r}")
    if source_particles < 1:
        raise ValueError(f"source_particles must be >= 1, got {source_particles!r}")
    rng = np.random.default_rng(seed)
    spec = _base_spec(timestep)
    arm = Arm()
    arm.add_to(spec, pos=[0.0, 0.0, TABLE_TOP])
    hand = spec.body(arm.hand_body)
    # Cup centre at the TCP; the cup's up axis is the hand's −x.
    cup_up_quat = [math.cos(-math.pi / 4), 0.0, math.sin(-math.pi / 4), 0.0]
    tcp = arm.tcp_offset
    R_up = np.array([[0, 0, -1.0], [0, 1, 0], [1.0, 0, 0]])  # cup frame in the hand frame
    cup_origin = np.array([0, 0, tcp]) - R_up @ [0, 0, SOURCE_CUP.height / 2]
    src_body = _mount_cup(spec, SOURCE_CUP, hand, pos=cup_origin, quat=cup_up_quat)
    src_body.add_site(name="source_lip", pos=SOURCE_LIP.tolist(), size=[0.004, 0, 0])
    TARGET_CUP.add_to(spec.worldbody, pos=POUR_TARGET_POS)
    # Target sensor geometry before building particles (its capacity sets the initial count).
    n_target = 0
    probe = LiquidHeight(0, inner_radius=TARGET_CUP.inner_radius, bottom=TARGET_CUP.wall,
                         top=TARGET_CUP.height, particle_body_ids=[],
                         particle_radius=PARTICLE_RADIUS)
    n_target = probe.particles_for(initial_fill)
    liquid = Liquid(n=source_particles + n_target, radius=PARTICLE_RADIUS, viscosity=viscosity)
    placeholder = np.zeros((liquid.n, 3))
    placeholder[:, 0] = 3.0 + np.arange(liquid.n) * 0.02  # moved into the cups after compiling
    liquid.add_to(spec.worldbody, placeholder)
    _soften_contacts(spec, timestep)
    model = spec.compile()
    data = mujoco.MjData(model)
    handle = arm.bind(model, data)
    liquid.bind(model)
    p, R = pour_tcp_pose(*start)
    handle.set_configuration(READY_POSE, opening=0.125)  # pads just outside the cup wall
    handle.inverse_kinematics(p, R, READY_POSE)
    src_id, tgt_id = model.body(SOURCE_CUP.name).id, model.body(TARGET_CUP.name).id
    src_local = column_positions(source_particles, inner_radius=SOURCE_CUP.inner_radius,
                                 bottom=SOURCE_CUP.wall, radius=PARTICLE_RADIUS, rng=rng)
    src_world = data.xpos[src_id] + src_local @ data.xmat[src_id].reshape(3, 3).T
    pos = [src_world]
    if n_target:
        pos.append(column_positions(n_target, inner_radius=TARGET_CUP.inner_radius,
                                    bottom=TARGET_CUP.wall, radius=PARTICLE_RADIUS, rng=rng)
                   + POUR_TARGET_POS)
    pos = np.concatenate(pos)
    for i, body_id in enumerate(liquid.body_ids):
        adr = model.jnt_qposadr[model.body_jntadr[body_id]]
        data.qpos[adr:adr + 3] = pos[i]
        data.qpos[adr + 3:adr + 7] = [1, 0, 0, 0]
    mujoco.mj_forward(model, data)
    height = LiquidHeight(tgt_id, inner_radius=TARGET_CUP.inner_radius, bottom=TARGET_CUP.wall,
                          top=TARGET_CUP.height, particle_body_ids=liquid.body_ids,
                          particle_radius=PARTICLE_RADIUS)
    source_height = LiquidHeight(src_id, inner_radius=SOURCE_CUP.inner_radius,
                                 bottom=SOURCE_CUP.wall, top=SOURCE_CUP.height,
                                 particle_body_ids=liquid.body_ids,
                                 particle_radius=PARTICLE_RADIUS, overfill=1.0)
    return RobotScene(model, data, handle, {
        "liquid": liquid, "height": height, "source_height": source_height,
        "target_body": tgt_id, "source_body": src_id, "n_target_initial": n_target,
        "lip_site": model.site("source_lip").id,
    })


# -- drinking ------------------------------------------------------------------------------------
DRINK_CUP = Container(name="cup", inner_radius=0.035, height=0.09, mass=0.15,
                      rgba=(0.95, 0.95, 0.95, 1.0))
HEAD_POS = np.array([1.0, 0.0, TABLE_TOP + 0.45])
"""The nose tip of the resting head (world); the face looks along world −x, at the robot."""
LIPS_IN_NOSE = np.array([-0.014, 0.0, -0.035])
"""Centre of the lips (a horizontal capsule of radius 12 mm) in the nose frame (x out of the
face, y to the head's left, z up)."""
LIPS_RADIUS = 0.012
CUP_RIM = np.array([DRINK_CUP.inner_radius + DRINK_CUP.wall, 0.0, DRINK_CUP.height])
"""The rim point that goes to the lips, in the cup frame (the face side)."""
# Nose frame: x = world −x (out of the face), y = world −y, z = up.
NOSE_R = np.array([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]])


def rot_y(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def drink_tcp_pose(rim_world, theta: float) -> tuple[np.ndarray, np.ndarray]:
    """World TCP pose with the cup's rim point at ``rim_world`` and the cup tilted by θ towards
    the face (about world y)."""
    centre = np.array([0.0, 0.0, DRINK_CUP.height / 2])
    return (np.asarray(rim_world) + rot_y(theta) @ (centre - CUP_RIM),
            rot_y(theta) @ POUR_HAND_R)


def drinking_scene(*, rim_start=(0.14, 0.0, -0.14), timestep: float = ROBOT_TIMESTEP,
                   lip_stiffness: float = 0.03) -> RobotScene:
    """The drinking scene: the iiwa holds a cup whose rim point starts at ``rim_start`` (in the
    nose frame of the resting head).

    The head is a mocap body (move it with ``extras["head"]`` and
    :func:`set_head`); its lips are a soft capsule (contact time constant ``lip_stiffness`` s).
    A touch sensor on the face side of the rim is the force-sensitive resistor.

    Returns
    -------
    RobotScene
        extras: ``head`` (mocap index), ``nose_site``, ``rim_site``, ``cup_body``,
        ``rim_sensor`` (sensor name).
    """
    spec = _base_spec(timestep)
    arm = Arm()
    arm.add_to(spec, pos=[0.0, 0.0, TABLE_TOP])
    hand = spec.body(arm.hand_body)
    cup_up_quat = [math.cos(-math.pi / 4), 0.0, math.sin(-math.pi / 4), 0.0]
    R_up = np.array([[0, 0, -1.0], [0, 1, 0], [1.0, 0, 0]])
    cup_origin = np.array([0, 0, arm.tcp_offset]) - R_up @ [0, 0, DRINK_CUP.height / 2]
    cup = _mount_cup(spec, DRINK_CUP, hand, pos=cup_origin, quat=cup_up_quat)
    cup.add_site(name="cup_rim", pos=CUP_RIM.tolist(), size=[0.004, 0, 0])
    # A smooth bead along the face side of the rim: the segmented wall tops alone make the
    # contact with the lips (and so the sensor) chatter.
    cup.add_geom(name="rim_bead", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                 fromto=[*(CUP_RIM + [-0.002, -0.02, 0.0]), *(CUP_RIM + [-0.002, 0.02, 0.0])],
                 size=[0.003, 0, 0], mass=0.001, rgba=[0.95, 0.95, 0.95, 1])
    cup.add_site(name="rim_touch", type=mujoco.mjtGeom.mjGEOM_BOX,
                 pos=(CUP_RIM + [0.0, 0.0, -0.005]).tolist(), size=[0.012, 0.03, 0.015],
                 rgba=[1, 0, 0, 0.2])
    spec.add_sensor(name="rim_force", type=mujoco.mjtSensor.mjSENS_TOUCH,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname="rim_touch")
    head = spec.worldbody.add_body(name="head", pos=HEAD_POS.tolist(), mocap=True)
    head.add_site(name="nose", size=[0.005, 0, 0], rgba=[1, 0.6, 0.5, 1])
    skin = [0.9, 0.75, 0.65, 1]
    head.add_geom(name="skull", type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, size=[0.09, 0.075, 0.11],
                  pos=[0.085, 0, 0.02], rgba=skin, contype=0, conaffinity=0)
    head.add_geom(name="nose_geom", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.012, 0, 0],
                  pos=[0.012, 0, 0], rgba=skin, contype=0, conaffinity=0)
    lips_world = NOSE_R @ LIPS_IN_NOSE
    head.add_geom(name="lips", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                  fromto=[*(lips_world + [0, -0.025, 0]), *(lips_world + [0, 0.025, 0])],
                  size=[LIPS_RADIUS, 0, 0], rgba=[0.8, 0.35, 0.35, 1],
                  solref=[lip_stiffness, 1.0], solimp=[0.0, 0.95, 0.01, 0.5, 2], condim=3)
    model = spec.compile()
    data = mujoco.MjData(model)
    handle = arm.bind(model, data)
    rim_world = HEAD_POS + NOSE_R @ np.asarray(rim_start, dtype=float)
    p, R = drink_tcp_pose(rim_world, 0.0)
    handle.set_configuration(READY_POSE, opening=2 * DRINK_CUP.outer_radius + 0.006)
    handle.inverse_kinematics(p, R, READY_POSE)
    return RobotScene(model, data, handle, {
        "head": int(model.body("head").mocapid[0]), "nose_site": model.site("nose").id,
        "rim_site": model.site("cup_rim").id, "cup_body": model.body("cup").id,
        "rim_sensor": "rim_force",
    })


def set_head(scene: RobotScene, position) -> None:
    """Move the head (its nose tip) to a world ``position`` (its orientation stays)."""
    scene.data.mocap_pos[scene.extras["head"]] = position


# -- handover ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class HandoverObject:
    """A box handed over: depth × width × height (m; width is between the finger pads), mass."""

    name: str
    size: tuple[float, float, float]
    mass: float
    rgba: tuple[float, float, float, float] = (0.3, 0.6, 0.9, 1.0)

    @property
    def width(self) -> float:
        return self.size[1]


TRAIN_OBJECTS = (
    HandoverObject("juice_box", (0.05, 0.06, 0.10), 0.30, (0.9, 0.6, 0.2, 1)),
    HandoverObject("tea_box", (0.07, 0.05, 0.12), 0.15, (0.3, 0.7, 0.3, 1)),
    HandoverObject("cereal_bar", (0.04, 0.04, 0.08), 0.08, (0.7, 0.3, 0.6, 1)),
)
TEST_OBJECTS = (
    HandoverObject("mug_box", (0.06, 0.07, 0.09), 0.35, (0.8, 0.8, 0.2, 1)),
    HandoverObject("sponge", (0.09, 0.05, 0.06), 0.03, (0.9, 0.9, 0.3, 1)),
    HandoverObject("soap", (0.05, 0.045, 0.09), 0.12, (0.5, 0.8, 0.9, 1)),
    HandoverObject("can", (0.06, 0.065, 0.11), 0.40, (0.8, 0.2, 0.2, 1)),
    HandoverObject("book", (0.12, 0.03, 0.15), 0.25, (0.4, 0.3, 0.2, 1)),
)
HAND_TRAIN = np.array([0.85, 0.0, TABLE_TOP + 0.30])
"""The person's grip point during the demonstrations (world)."""
HAND_TEST = (
    np.array([0.85, -0.06, TABLE_TOP + 0.30]),
    np.array([0.85, 0.06, TABLE_TOP + 0.30]),
    np.array([0.82, 0.0, TABLE_TOP + 0.34]),
    np.array([0.88, 0.0, TABLE_TOP + 0.26]),
)
HANDOVER_STARTS = (np.array([0.65, -0.22, TABLE_TOP + 0.22]),
                   np.array([0.65, 0.22, TABLE_TOP + 0.22]))
GRIP_SQUEEZE = 0.02
"""The gripper is commanded this much narrower than the object (m): the grip force."""


def handover_scene(obj: HandoverObject, *, start=HANDOVER_STARTS[0], hand=HAND_TRAIN,
                   timestep: float = ROBOT_TIMESTEP) -> RobotScene:
    """The iiwa holds ``obj`` at TCP position ``start``; a person's hand (mocap) waits at
    ``hand``.

    The object is a free body held by friction alone: opening the gripper drops it unless the
    person holds it (see :class:`taskgames.sim.person.Person`).

    Returns
    -------
    RobotScene
        extras: ``object_body``, ``hand`` (mocap index), ``hand_site``, ``object`` (the
        HandoverObject), ``grip_command`` (the closed-gripper servo target, m).
    """
    spec = _base_spec(timestep)
    arm = Arm(grip_force=60.0)
    arm.add_to(spec, pos=[0.0, 0.0, TABLE_TOP])
    body = spec.worldbody.add_body(name="object", pos=[0.0, 0.0, 2.0])
    body.add_freejoint(name="object_free")
    body.add_geom(name="object_geom", type=mujoco.mjtGeom.mjGEOM_BOX,
                  size=[s / 2 for s in obj.size], mass=obj.mass, rgba=list(obj.rgba),
                  friction=[1.2, 0.02, 0.0001], condim=4, solref=[0.005, 1])
    person = spec.worldbody.add_body(name="person_hand", pos=list(hand), mocap=True)
    person.add_site(name="grip_point", size=[0.006, 0, 0], rgba=[0, 0, 1, 1])
    person.add_geom(name="palm", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.045, 0.015, 0.05],
                    pos=[0.0, 0.0, -0.03], quat=[0.7071, 0, 0, 0.7071],
                    rgba=[0.9, 0.75, 0.65, 0.6], contype=0, conaffinity=0)
    _soften_contacts(spec, timestep)
    model = spec.compile()
    data = mujoco.MjData(model)
    handle = arm.bind(model, data)
    handle.set_configuration(READY_POSE, opening=obj.width + 0.004)
    handle.inverse_kinematics(np.asarray(start, dtype=float), POUR_HAND_R, READY_POSE)
    p, R = handle.ee_pose()
    obj_id = model.body("object").id
    adr = model.jnt_qposadr[model.body_jntadr[obj_id]]
    data.qpos[adr:adr + 3] = p
    data.qpos[adr + 3:adr + 7] = [1, 0, 0, 0]
    grip = obj.width - GRIP_SQUEEZE
    handle.command_opening(grip)
    mujoco.mj_forward(model, data)
    for _ in range(int(0.3 / timestep)):  # close the fingers on the object
        mujoco.mj_step(model, data)
    return RobotScene(model, data, handle, {
        "object_body": obj_id, "hand": int(model.body("person_hand").mocapid[0]),
        "hand_site": model.site("grip_point").id, "object": obj, "grip_command": grip,
    })

