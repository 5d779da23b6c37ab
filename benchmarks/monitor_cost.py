"""Cost of the world and contact monitors over bare MuJoCo stepping, and the size of their logs.

A scene of N free spheres (5 mm, frictionless among themselves) in a box on a plane; the box is
a mocap body that tilts by 110 degrees between 0.5 s and 1.5 s, so the spheres fall, settle, and
pour out over its rim; every step the spheres' angular velocities are damped as the paper's
viscosity level 3 does (times 0.85). Solver CG, 20 iterations, 10 line-search iterations,
tolerance 1e-5, 1 ms step (the kitchen's settings). For each N the same steps run bare and with
(``sample`` after every step plus the final ``table()``), in pairs of alternating order, several
times, timed in CPU seconds of this process (``time.process_time``: the machine may be shared);
we print medians, real-time factors (simulated seconds per CPU second), the median of the
paired overhead ratios, and the Parquet bytes per simulated second (stored as ``write_episode``
stores them) against a raw dump of every object's and every touching pair's state at every step
in the same columns (88 bytes per world row, 56 per contact row).

    .venv/bin/python benchmarks/monitor_cost.py [--sizes 50 100 200 400] [--seconds 2] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from taskgames.record.collect import KITCHEN_TOLERANCES
from taskgames.record.contact_monitor import ContactMonitor
from taskgames.record.parquet_io import storage_order, write_table
from taskgames.record.world_monitor import WorldMonitor

G = mujoco.mjtGeom
WORLD_ROW = 8 + 4 + 19 * 4  # bytes of one WORLD_SCHEMA row, uncompressed
CONTACT_ROW = 8 + 4 + 4 + 4 + 9 * 4
DAMPING = 1 - 0.05 * 3  # the paper's viscosity: angular velocity times (1 - 0.05 d), d = 3


def scene(n: int, seed: int = 0) -> mujoco.MjModel:
    rng = np.random.default_rng(seed)
    spec = mujoco.MjSpec()
    o = spec.option
    o.timestep, o.solver, o.iterations, o.ls_iterations, o.tolerance = (
        0.001, mujoco.mjtSolver.mjSOL_CG, 20, 10, 1e-5)
    spec.worldbody.add_geom(type=G.mjGEOM_PLANE, size=[1, 1, 0.1], friction=[0.4, 0.005, 1e-4])
    box = spec.worldbody.add_body(name="box", pos=[0, 0, 0.05], mocap=True)
    half = 0.03 + 0.01 * (n / 50) ** (1 / 3)
    walls = [([0, 0, -0.005], [half, half, 0.005]), ([half, 0, 0.04], [0.004, half, 0.045]),
             ([-half, 0, 0.04], [0.004, half, 0.045]), ([0, half, 0.04], [half, 0.004, 0.045]),
             ([0, -half, 0.04], [half, 0.004, 0.045])]
    for pos, size in walls:
        box.add_geom(type=G.mjGEOM_BOX, pos=pos, size=size, friction=[0.4, 0.005, 1e-4])
    per_layer = max(1, int((2 * half / 0.012) ** 2))
    for i in range(n):
        b = spec.worldbody.add_body(name=f"mix_{i:03d}", pos=[
            rng.uniform(-half + 0.008, half - 0.008), rng.uniform(-half + 0.008, half - 0.008),
            0.06 + 0.011 * (i // per_layer)])
        b.add_freejoint()
        b.add_geom(type=G.mjGEOM_SPHERE, size=[0.005, 0, 0], condim=1, solref=[0.005, 1],
                   density=1000)
    return spec.compile()


CONFIGS = {
    "world": dict(world=True, contacts=False),
    "contacts": dict(world=False, contacts=True),
    "both": dict(world=True, contacts=True),
    "both-np": dict(world=True, contacts=True, ignore=[("mix_*", "mix_*")]),
}
"""Monitor sets: ``both-np`` skips particle-particle pairs (``ignore=[("mix_*", "mix_*")]``)."""


def run(model: mujoco.MjModel, steps: int, config: str | None, tolerances=None):
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cfg = CONFIGS[config] if config else {}
    monitored = bool(cfg)
    world = WorldMonitor(model, tolerances=tolerances) if cfg.get("world") else None
    contacts = (ContactMonitor(model, tolerances=tolerances, ignore=cfg.get("ignore", ()))
                if cfg.get("contacts") else None)
    mons = [m for m in (world, contacts) if m is not None]
    quat = np.zeros(4)
    axis = np.array([0.0, 1.0, 0.0])
    ang = data.qvel.reshape(-1, 6)[:, 3:]
    t0 = time.process_time()
    for _ in range(steps):
        angle = np.deg2rad(110) * min(max(data.time - 0.5, 0.0), 1.0)
        mujoco.mju_axisAngle2Quat(quat, axis, angle)
        data.mocap_quat[0] = quat
        mujoco.mj_step(model, data)
        ang[:] *= DAMPING
        for m in mons:
            m.sample(data)
    tables = [m.table() for m in mons] if monitored else None
    return time.process_time() - t0, data.qpos.copy(), tables


def raw_bytes(model: mujoco.MjModel, steps: int, n_objects: int) -> int:
    """Bytes of a raw dump: every object and every touching object pair at every step."""
    data = mujoco.MjData(model)
    mon = ContactMonitor(model, chunk=steps + 1, max_contacts=10**9)
    quat = np.zeros(4)
    for _ in range(steps):
        angle = np.deg2rad(110) * min(max(data.time - 0.5, 0.0), 1.0)
        mujoco.mju_axisAngle2Quat(quat, [0, 1, 0], angle)
        data.mocap_quat[0] = quat
        mujoco.mj_step(model, data)
        data.qvel.reshape(-1, 6)[:, 3:] *= DAMPING
        mon.sample(data)
    pair_steps = mon.pair_states()[0].size
    return steps * n_objects * WORLD_ROW + pair_steps * CONTACT_ROW


KITCHEN = KITCHEN_TOLERANCES
"""The kitchen's tolerances, for ``--tolerances kitchen`` (imported: a copy here had gone
stale)."""


def _keys(config: str) -> list[tuple[str, ...]]:
    cfg = CONFIGS[config]
    return ([("obj",)] if cfg["world"] else []) + ([("o1", "o2")] if cfg.get("contacts") else [])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 100, 200, 400])
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--configs", nargs="+", default=["both", "both-np"], choices=list(CONFIGS))
    ap.add_argument("--tolerances", choices=["default", "kitchen"], default="default")
    args = ap.parse_args()
    tol = KITCHEN if args.tolerances == "kitchen" else None
    steps = round(args.seconds / 0.001)
    print(f"{args.seconds} s simulated ({steps} steps of 1 ms), {args.repeats} paired repeats, "
          f"CPU time, medians, {args.tolerances} tolerances, MuJoCo {mujoco.__version__}")
    head = (f"{'N':>4} {'monitors':>8} {'bare ms/step':>12} {'mon ms/step':>11} {'RTF bare':>8} "
            f"{'RTF mon':>7} {'overhead':>8} {'world rows':>10} {'contact rows':>12} "
            f"{'KB/s':>7} {'raw KB/s':>9} {'smaller':>7}")
    print(head)
    for n in args.sizes:
        model = scene(n)
        raw = raw_bytes(model, steps, n + 1)
        for config in args.configs:
            bare, mon, ratio = [], [], []
            run(model, 50, config, tol)  # compile and warm up
            for r in range(args.repeats):
                # Alternate the order and pair the runs: the machine's load drifts.
                if r % 2:
                    tm, qm, tables = run(model, steps, config, tol)
                    tb, qb, _ = run(model, steps, None)
                else:
                    tb, qb, _ = run(model, steps, None)
                    tm, qm, tables = run(model, steps, config, tol)
                assert np.array_equal(qb, qm), "monitors must not change the simulation"
                bare.append(tb)
                mon.append(tm)
                ratio.append(tm / tb)
            b, m = statistics.median(bare), statistics.median(mon)
            over = statistics.median(ratio) - 1
            with tempfile.TemporaryDirectory() as tmp:
                size = sum(write_table(storage_order(t, keys), Path(tmp) / f"{i}.parquet")
                           for i, (t, keys) in enumerate(zip(tables, _keys(config),
                                                              strict=True)))
            rows = [t.num_rows for t in tables]
            wr = rows[0] if CONFIGS[config]["world"] else 0
            cr = rows[-1] if CONFIGS[config]["contacts"] else 0
            print(f"{n:>4} {config:>8} {1e3 * b / steps:>12.3f} {1e3 * m / steps:>11.3f} "
                  f"{args.seconds / b:>8.2f} {args.seconds / m:>7.2f} {over:>+8.1%} "
                  f"{wr:>10} {cr:>12} {size / args.seconds / 1e3:>7.1f} "
                  f"{raw / args.seconds / 1e3:>9.1f} {raw / size:>6.1f}x", flush=True)


if __name__ == "__main__":
    main()
