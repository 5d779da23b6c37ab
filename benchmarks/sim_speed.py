"""Simulator speed: bare MuJoCo stepping vs our step (hand PID + viscosity + monitors).

Side by side in one run on the same compiled model and the same states: every physics step
of a scripted pour is timed in its parts, ``mj_step`` alone (what bare MuJoCo costs) and our
additions (player, hand PID, viscosity damping, world and contact monitors). Times are CPU
seconds of the stepping thread (``time.thread_time``: "on one core", little affected by other
load on the machine) **summed over every step of whole trials**; per-step figures are those
sums over the number of steps (means, never medians: the world monitor does its work in
batches of up to 250 steps, and a median of blocks would skip the blocks that hold it).

Printed per particle count, pooled over ``--repeats`` trials (min-max of the trials in
brackets):

* whole trial: bare ``mj_step`` and our full step in ms/step and as real-time factors, and the
  overheads over bare ``mj_step``: "monitors" = world + contact monitors, "all ours" =
  monitors + player + hand PID + viscosity;
* the same overheads split into the warm-up (the first simulated second of each trial: the hand
  reaches for the mug) and the steady state (the rest);
* the process's one-off cost: ``record.contact_monitor.warm_up()`` (numba loading the cached
  kernels of the monitors, the hand's controller and the particle count, ~0.2-0.5 s; the game
  server's workers call it before play) is timed first, then one trial is played before the
  timed ones and not counted in them; steps of it that still load a kernel are printed too;
* bytes written per simulated second against a raw dump of every state at every step.

Above 150 particles they are made smaller so that the mix still fits the mug. Trials of the
particle counts are interleaved (64, 100, 200, 64, 100, ...) so that a change of the
machine's load spreads over all of them; the load average is printed before and after.

    .venv/bin/python benchmarks/sim_speed.py [--particles 64 100 200] [--seconds 6] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from taskgames.games import PourNoSpill
from taskgames.players import ScriptedPlayer
from taskgames.players.play import observe
from taskgames.record import kernels, write_episode
from taskgames.record.collect import KITCHEN_TOLERANCES
from taskgames.record.contact_monitor import warm_up
from taskgames.record.runner import Recorder, build_meta
from taskgames.sim import hand_pid, kitchen
from taskgames.sim.kitchen import Kitchen

RAW_WORLD_ROW = 8 + 4 + 19 * 4  # time, object id, pos/quat/lin_vel/ang_vel/bbox as float32
RAW_CONTACT_ROW = 8 + 4 + 4 + 4 + 9 * 4  # time, o1, o2, num, force/torque/normal
WARMUP_S = 1.0  # the first simulated second of each trial, reported apart
PARTS = ("bare", "player", "viscosity", "monitors")


_KERNELS = [getattr(mod, name) for mod in (kernels, hand_pid, kitchen) for name in dir(mod)
            if hasattr(getattr(mod, name), "signatures")]  # numba dispatchers (monitors, hand)


def _kernels_loaded() -> int:
    """How many of the compiled kernels (monitors, hand, counts) have run in this process."""
    return sum(bool(f.signatures) for f in _KERNELS)


def run(n: int, seconds: float, seed: int = 0, sizes: bool = True) -> dict:
    """One trial of ``seconds`` simulated seconds; per-step CPU times of each part."""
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
    t = {p: np.empty(steps) for p in PARTS}
    first_load: list[tuple[int, float]] = []  # (step, CPU of ours) of steps that load kernels
    obj_of_body = np.full(m.nbody, -1)
    for i, name in enumerate(rec.world.names):
        obj_of_body[m.body(name).id] = i
    pairs = 0
    cmd = None
    pc = time.thread_time
    for s in range(steps):
        loaded = _kernels_loaded()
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
        t["player"][s] = t1 - t0
        t["bare"][s] = t2 - t1
        t["viscosity"][s] = t3 - t2
        t["monitors"][s] = t4 - t3
        if _kernels_loaded() != loaded:
            first_load.append((s, t4 - t0))
        if sizes and d.ncon:
            g = d.contact.geom[: d.ncon]
            ob = obj_of_body[m.geom_bodyid[g]]
            ob = ob[(ob[:, 0] >= 0) & (ob[:, 1] >= 0) & (ob[:, 0] != ob[:, 1])]
            pairs += len(np.unique(np.sort(ob, axis=1), axis=0))
    t0 = pc()
    world, contacts, inputs = rec.tables()  # the last partial batch of both monitors
    t_tables = pc() - t0
    out = {"n": n, "steps": steps, "dt": m.opt.timestep,
           "warm_steps": int(round(WARMUP_S / m.opt.timestep)), "t": t,
           "t_tables": t_tables, "first_load": first_load}
    if sizes:
        tmp = Path(tempfile.mkdtemp())
        meta = build_meta(game, {"viscosity": 3, "container": "mug", "fill_level": None}, 0,
                          player="scripted", seed=seed, kitchen=k,
                          tolerances=dict(KITCHEN_TOLERANCES), t_begin=0.0,
                          status="complete", score={}, session_seed=0, episode="bench")
        write_episode(tmp / "bench", meta, world, contacts, inputs)
        written = sum(f.stat().st_size for f in (tmp / "bench").glob("*.parquet"))
        shutil.rmtree(tmp)
        raw = steps * len(rec.world.names) * RAW_WORLD_ROW + pairs * RAW_CONTACT_ROW
        out.update(bytes_per_s=written / seconds, raw_per_s=raw / seconds, ratio=raw / written)
    return out


def _sums(r: dict, part: slice) -> dict[str, float]:
    """CPU seconds of each part over the steps ``part``; the final flush goes to the monitors
    of the steady part (it is the last batch's work)."""
    s = {p: float(r["t"][p][part].sum()) for p in PARTS}
    if part.stop is None:
        s["monitors"] += r["t_tables"]
    s["ours"] = s["player"] + s["viscosity"] + s["monitors"]
    s["steps"] = len(range(*part.indices(r["steps"])))
    return s


def summarise(trials: list[dict], part: str) -> dict:
    """Pooled sums over the trials and the spread of the per-trial overheads."""
    rows = []
    for r in trials:
        w = r["warm_steps"]
        rows.append(_sums(r, {"whole": slice(0, None), "warm": slice(0, w),
                              "steady": slice(w, None)}[part]))
    tot = {k: sum(s[k] for s in rows) for k in rows[0]}
    mon = [s["monitors"] / s["bare"] for s in rows]
    ours = [s["ours"] / s["bare"] for s in rows]
    dt = trials[0]["dt"]
    return {"bare_ms": 1e3 * tot["bare"] / tot["steps"],
            "ours_ms": 1e3 * (tot["bare"] + tot["ours"]) / tot["steps"],
            "rtf_bare": tot["steps"] * dt / tot["bare"],
            "rtf_ours": tot["steps"] * dt / (tot["bare"] + tot["ours"]),
            "mon": tot["monitors"] / tot["bare"], "mon_lo": min(mon), "mon_hi": max(mon),
            "ours": tot["ours"] / tot["bare"], "ours_lo": min(ours), "ours_hi": max(ours),
            "parts": {p: tot[p] / tot["bare"] for p in ("player", "viscosity", "monitors")}}


def _pct(x: float, lo: float, hi: float) -> str:
    return f"+{100 * x:4.1f} % [{100 * lo:4.1f}-{100 * hi:4.1f}]"


def _timer_cost(n: int = 20000) -> float:
    """CPU seconds of one ``time.thread_time()`` call (each timed part includes about one)."""
    pc = time.thread_time
    t0 = pc()
    for _ in range(n):
        pc()
    return (pc() - t0) / n


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, nargs="+", default=[64, 100, 200])
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--repeats", type=int, default=3, help="timed trials per particle count")
    args = ap.parse_args()
    load0 = os.getloadavg()
    print(f"MuJoCo {mujoco.__version__}, 1 ms step, CG solver; pour-no-spill, viscosity 3, "
          f"{args.seconds:g} s of a scripted pour per trial, {args.repeats} trials per row")
    print(f"{_cpu_name()}, {os.cpu_count()} CPUs; load average {load0[0]:.2f} {load0[1]:.2f} "
          f"{load0[2]:.2f} before")

    # The process's one-off cost: numba loading the cached kernels, as the game server and the
    # collect workers pay it before play (warm_up); then a first trial, not counted either.
    t0 = time.thread_time()
    warm_up()
    t_warm = time.thread_time() - t0
    cold = run(args.particles[0], min(args.seconds, 2.0), sizes=False)
    w0 = time.perf_counter()
    trials: dict[int, list[dict]] = {n: [] for n in args.particles}
    for _ in range(args.repeats):
        for n in args.particles:
            trials[n].append(run(n, args.seconds, sizes=not trials[n]))
    wall = time.perf_counter() - w0
    load1 = os.getloadavg()

    print("\nWhole trials: CPU summed over every step (means per step), overheads over bare "
          "mj_step [min-max of the trials]")
    print(f"{'particles':>9} {'bare ms':>8} {'ours ms':>8} {'bare RTF':>9} {'ours RTF':>9} "
          f"{'monitors':>20} {'all ours':>20}")
    for n in args.particles:
        s = summarise(trials[n], "whole")
        print(f"{n:>9} {s['bare_ms']:>8.3f} {s['ours_ms']:>8.3f} {s['rtf_bare']:>8.2f}x "
              f"{s['rtf_ours']:>8.2f}x {_pct(s['mon'], s['mon_lo'], s['mon_hi']):>20} "
              f"{_pct(s['ours'], s['ours_lo'], s['ours_hi']):>20}")

    print(f"\nSplit: warm-up (first {WARMUP_S:g} s of each trial) vs steady state (the rest)")
    print(f"{'particles':>9} {'warm-up monitors':>20} {'warm-up all ours':>20} "
          f"{'steady monitors':>20} {'steady all ours':>20}")
    for n in args.particles:
        w, s = summarise(trials[n], "warm"), summarise(trials[n], "steady")
        print(f"{n:>9} {_pct(w['mon'], w['mon_lo'], w['mon_hi']):>20} "
              f"{_pct(w['ours'], w['ours_lo'], w['ours_hi']):>20} "
              f"{_pct(s['mon'], s['mon_lo'], s['mon_hi']):>20} "
              f"{_pct(s['ours'], s['ours_lo'], s['ours_hi']):>20}")

    print("\nParts of 'all ours' over whole trials, % of bare mj_step")
    print(f"{'particles':>9} {'monitors':>9} {'player+PID':>11} {'viscosity':>10}")
    for n in args.particles:
        p = summarise(trials[n], "whole")["parts"]
        print(f"{n:>9} {100 * p['monitors']:>8.1f}% {100 * p['player']:>10.1f}% "
              f"{100 * p['viscosity']:>9.1f}%")

    print("\nSize written (first trial of each row) vs a raw dump of every state at every step")
    print(f"{'particles':>9} {'KB/sim-s':>9} {'raw KB/s':>9} {'smaller':>8}")
    for n in args.particles:
        r = trials[n][0]
        print(f"{n:>9} {r['bytes_per_s'] / 1e3:>9.0f} {r['raw_per_s'] / 1e3:>9.0f} "
              f"{r['ratio']:>7.1f}x")

    print(f"\nOnce per process (not in the figures above): record.contact_monitor.warm_up() "
          f"took {1e3 * t_warm:.0f} ms CPU (numba loading the cached kernels of the monitors, "
          "the hand and the counts; without it the first trial's first steps pay this).")
    load_steps = ", ".join(f"step {s}: {1e3 * c:.0f} ms" for s, c in cold["first_load"])
    cold_mon = _sums(cold, slice(0, None))
    print(f"After it, in the process's first (untimed) trial: the first steps that call "
          f"the compiled kernels (monitors, hand, counts) cost "
          f"{1e3 * sum(c for _, c in cold['first_load']):.0f} ms CPU "
          f"({load_steps or 'none: already loaded'}); the whole first trial "
          f"({cold['steps']} steps, {cold['n']} particles) spent "
          f"{1e3 * cold_mon['monitors']:.0f} ms in the monitors against "
          f"{1e3 * cold_mon['bare']:.0f} ms in mj_step.")
    print(f"Each timed part includes about one thread_time() call: {1e6 * _timer_cost():.2f} "
          "µs here.")
    print(f"Timed trials took {wall:.0f} s of wall time; load average {load1[0]:.2f} "
          f"{load1[1]:.2f} {load1[2]:.2f} after.")


if __name__ == "__main__":
    main()
