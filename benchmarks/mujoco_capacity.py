"""How many real-time kitchens can this machine step with bare MuJoCo (no monitors, no player)?

The ceiling for concurrent web players (issue 15): N processes each step the 64-particle
kitchen (hand still, the mix resting in the mug) with nothing but ``mj_step`` and report their
real-time factors and CPU per step. If N bare processes fall below 1.0x, N players cannot be
served in real time on this machine by any code of ours.

    .venv/bin/python benchmarks/mujoco_capacity.py [--processes 1 2 4] [--steps 4000]
"""

from __future__ import annotations

import argparse
import os
import time
from multiprocessing import Pool

import mujoco
import numpy as np


def _run(args: tuple[int, int]) -> tuple[float, float]:
    from taskgames.sim.kitchen import Kitchen

    seed, steps = args
    k = Kitchen(container="mug", n_particles=64, viscosity=3, rng=np.random.default_rng(seed))
    k.settle()
    m, d = k.model, k.data
    w0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return steps * m.opt.timestep / wall, 1e3 * cpu / steps


def _whole(hi: int):
    """An argparse type: a whole number from 1 to ``hi`` (a bad one exits 2 with one line)."""
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            n = 0
        if not 1 <= n <= hi:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number from 1 to {hi}")
        return n
    return parse


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--processes", type=_whole(256), nargs="+", default=[1, 2, 4])
    ap.add_argument("--steps", type=_whole(10_000_000), default=4000)
    args = ap.parse_args()
    print(f"{os.cpu_count()} CPUs; load average {os.getloadavg()[0]:.2f}; bare mj_step of the "
          f"64-particle kitchen, {args.steps} steps of 1 ms per process")
    print(f"{'processes':>9} {'real-time factor each':>30} {'ms CPU / step':>24}")
    for n in args.processes:
        with Pool(n) as pool:
            out = pool.map(_run, [(i, args.steps) for i in range(n)])
        rtf = " ".join(f"{r:.2f}" for r, _ in out)
        cpu = " ".join(f"{c:.3f}" for _, c in out)
        print(f"{n:>9} {rtf:>30} {cpu:>24}")


if __name__ == "__main__":
    main()
