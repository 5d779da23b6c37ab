"""Simulator speed: bare MuJoCo stepping vs our step (hand PID + viscosity + monitors).

Side by side in one run on the same compiled model and the same states: every physics step
of a scripted pour is timed in its parts, ``mj_step`` alone (what bare MuJoCo costs) and our
additions (hand controller, viscosity damping, world and contact monitors). Prints real-time
factors on this core, the monitors' overhead over bare stepping, and the bytes written per
simulated second against a raw dump of every state of every object at every step.

Columns: RTF = simulated time / CPU time of the stepping thread (one core, little affected by
other load on the machine); "monitors" = world + contact monitors' time over bare ``mj_step``
time; "all ours" = monitors + hand PID + player + viscosity over bare time. Above 150 particles
they are made smaller so that the mix still fits the mug.

    .venv/bin/python benchmarks/sim_speed.py [--particles 50 100 200 400] [--seconds 6]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from taskgames.games import PourNoSpill
from taskgames.players import ScriptedPlayer
from taskgames.players.play import observe
from taskgames.record import write_episode
from taskgames.record.collect import KITCHEN_TOLERANCES
from taskgames.record.runner import Recorder, build_meta
from taskgames.sim.kitchen import Kitchen

RAW_WORLD_ROW = 8 + 4 + 19 * 4  # time, object id, pos/quat/lin_vel/ang_vel/bbox as float32
RAW_CONTACT_ROW = 8 + 4 + 4 + 4 + 9 * 4  # time, o1, o2, num, force/torque/normal


def run(n: int, seconds: float, seed: int = 0) -> dict:
    game = PourNoSpill(n_particles=n)
    rng = np.random.default_rng(seed)
    # The mug holds 150 particles of 5 mm; more particles are made smaller to fit the same mix.
    radius = 0.005 * min(1.0, (150 / n) ** (1 / 3) * 0.97)
    k = Kitchen(container="mug", n_particles=n, viscosity=3, rng=rng, particle_radius=radius)
    k.settle()
    player = ScriptedPlayer(k, trial_index=0, rng=rng)
    rec = Recorder(k, tolerances=KITCHEN_TOLERANCES)
    m, d = k.model, k.data
    every = int(round(player.update_period / m.opt.timestep))
    steps = int(round(seconds / m.opt.timestep))
    t_step = np.empty(steps)
    t_ours = np.empty(steps)
    t_mon = np.empty(steps)
    obj_of_body = np.full(m.nbody, -1)
    for i, name in enumerate(rec.world.names):
        obj_of_body[m.body(name).id] = i
    pairs = 0
    cmd = None
    # CPU time of this thread: the figures then mean "on one core", whatever else runs.
    pc = time.thread_time
    for s in range(steps):
        t0 = pc()
        if s % every == 0:
            cmd = player.command(observe(k))
            rec.command(k.time, cmd)
        k.hand.control(d, cmd, m.opt.timestep)
        t1 = pc()
        mujoco.mj_step(m, d)
        t2 = pc()
        k.liquid.apply_viscosity(d)
        t3 = pc()
        rec.step(k)
        t4 = pc()
        t_step[s] = t2 - t1
        t_ours[s] = (t1 - t0) + (t4 - t2)
        t_mon[s] = t4 - t3
        if d.ncon:
            g = d.contact.geom[: d.ncon]
            ob = obj_of_body[m.geom_bodyid[g]]
            ob = ob[(ob[:, 0] >= 0) & (ob[:, 1] >= 0) & (ob[:, 0] != ob[:, 1])]
            pairs += len(np.unique(np.sort(ob, axis=1), axis=0))
    world, contacts, inputs = rec.tables()
    tmp = Path(tempfile.mkdtemp())
    meta = build_meta(game, {"viscosity": 3, "container": "mug", "fill_level": None}, 0,
                      player="scripted", seed=seed, kitchen=k,
                      tolerances=dict(KITCHEN_TOLERANCES), t_begin=0.0, status="complete",
                      score={}, session_seed=0, episode="bench")
    write_episode(tmp / "bench", meta, world, contacts, inputs)
    written = sum(f.stat().st_size for f in (tmp / "bench").glob("*.parquet"))
    shutil.rmtree(tmp)
    raw = steps * len(rec.world.names) * RAW_WORLD_ROW + pairs * RAW_CONTACT_ROW
    # Medians over 100-step blocks: robust to the machine's noise.
    blocks = steps // 100
    bare = np.median(t_step[: blocks * 100].reshape(blocks, 100).sum(1))
    ours = np.median((t_step + t_ours)[: blocks * 100].reshape(blocks, 100).sum(1))
    extra = np.median(t_ours[: blocks * 100].reshape(blocks, 100).sum(1))
    mon = np.median(t_mon[: blocks * 100].reshape(blocks, 100).sum(1))
    sim_block = 100 * m.opt.timestep
    return {"n": n, "rtf_bare": sim_block / bare, "rtf_ours": sim_block / ours,
            "overhead": mon / bare, "all_extra": extra / bare, "bytes_per_s": written / seconds,
            "raw_per_s": raw / seconds, "ratio": raw / written}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, nargs="+", default=[50, 80, 100, 200, 400])
    ap.add_argument("--seconds", type=float, default=6.0)
    args = ap.parse_args()
    print(f"MuJoCo {mujoco.__version__}, 1 ms step, CG solver; pour-no-spill, viscosity 3, "
          f"{args.seconds:.0f} s of a scripted pour per row (medians over 100-step blocks)")
    hdr = (f"{'particles':>9} {'bare RTF':>9} {'ours RTF':>9} {'monitors':>9} {'all ours':>9} "
           f"{'KB/sim-s':>9} {'raw KB/s':>9} {'smaller':>8}")
    print(hdr)
    for n in args.particles:
        r = run(n, args.seconds)
        print(f"{r['n']:>9} {r['rtf_bare']:>8.2f}x {r['rtf_ours']:>8.2f}x "
              f"{100 * r['overhead']:>8.1f}% {100 * r['all_extra']:>8.1f}% "
              f"{r['bytes_per_s'] / 1e3:>9.0f} "
              f"{r['raw_per_s'] / 1e3:>9.0f} {r['ratio']:>7.1f}x")


if __name__ == "__main__":
    main()
