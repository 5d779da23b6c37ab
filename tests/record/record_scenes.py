"""Tiny MuJoCo scenes built with MjSpec for the recording tests."""

from __future__ import annotations

import mujoco
import numpy as np

G = mujoco.mjtGeom


def _spec(cone=mujoco.mjtCone.mjCONE_PYRAMIDAL) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.001
    spec.option.solver = mujoco.mjtSolver.mjSOL_CG
    spec.option.iterations = 20
    spec.option.ls_iterations = 10
    spec.option.tolerance = 1e-5
    spec.option.cone = cone
    spec.worldbody.add_geom(name="floor", type=G.mjGEOM_PLANE, size=[1, 1, 0.1])
    return spec


def falling_box(cone=mujoco.mjtCone.mjCONE_PYRAMIDAL, condim: int = 3) -> mujoco.MjModel:
    """A box (with a child capsule on a hinge) dropped tilted onto a plane, spinning."""
    spec = _spec(cone)
    box = spec.worldbody.add_body(name="box", pos=[0, 0, 0.2], quat=[0.92, 0.2, 0.3, 0.1])
    box.add_freejoint()
    box.add_geom(type=G.mjGEOM_BOX, size=[0.05, 0.03, 0.02], condim=condim)
    arm = box.add_body(name="arm", pos=[0.05, 0, 0])
    arm.add_joint(type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0])
    arm.add_geom(type=G.mjGEOM_CAPSULE, size=[0.01, 0.03, 0], pos=[0.03, 0, 0],
                 quat=[0.707, 0, 0.707, 0], condim=condim)
    spec.worldbody.add_body(name="").add_geom(type=G.mjGEOM_SPHERE, size=[0.01, 0, 0],
                                              pos=[0.5, 0.5, 0.01])
    return spec.compile()


def spheres_in_cup(n: int = 6, seed: int = 0, cone=mujoco.mjtCone.mjCONE_PYRAMIDAL
                   ) -> mujoco.MjModel:
    """``n`` free spheres dropped into an open box-walled cup standing on a plane."""
    rng = np.random.default_rng(seed)
    spec = _spec(cone)
    cup = spec.worldbody.add_body(name="cup", pos=[0, 0, 0])
    cup.add_freejoint()
    walls = [([0, 0, 0.005], [0.04, 0.04, 0.005]), ([0.04, 0, 0.04], [0.004, 0.04, 0.04]),
             ([-0.04, 0, 0.04], [0.004, 0.04, 0.04]), ([0, 0.04, 0.04], [0.04, 0.004, 0.04]),
             ([0, -0.04, 0.04], [0.04, 0.004, 0.04])]
    for pos, size in walls:
        cup.add_geom(type=G.mjGEOM_BOX, pos=pos, size=size, mass=0.05)
    for i in range(n):
        b = spec.worldbody.add_body(name=f"p{i}", pos=[rng.uniform(-0.02, 0.02),
                                                       rng.uniform(-0.02, 0.02),
                                                       0.03 + 0.012 * i])
        b.add_freejoint()
        b.add_geom(type=G.mjGEOM_SPHERE, size=[0.005, 0, 0], condim=1 if i % 2 else 3,
                   solref=[0.005, 1])
    return spec.compile()
