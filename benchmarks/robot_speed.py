"""Robot speed: arm-alone physics vs real time, learned-model velocity calls vs the 1 kHz budget.

Run: .venv/bin/python benchmarks/robot_speed.py   (prints medians of 5 repeats and ratios)
"""

from __future__ import annotations

import statistics
import time

import mujoco
import numpy as np

from taskgames.control.taskspace import TaskSpaceController
from taskgames.learn.ds import ExtGMM, GeoGMM
from taskgames.sim.arm import standalone_arm


def _median(fn, repeats=5):
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def main() -> None:
    model, data, arm = standalone_arm()
    ctl = TaskSpaceController(arm)
    n = 5000  # 10 s of simulated time

    def physics():
        for _ in range(n):
            mujoco.mj_step(model, data)

    def controlled():
        for _ in range(n):
            ctl.step(np.array([0.01, 0, 0, 0, 0, 0]), 0.002)
            mujoco.mj_step(model, data)

    t_phys, t_ctl = _median(physics), _median(controlled)
    print(f"arm alone, 10 s simulated: {t_phys:.3f} s  ({10 / t_phys:.0f}x real time)")
    print(f"arm + DLS controller every step: {t_ctl:.3f} s  ({10 / t_ctl:.0f}x real time)")
    rng = np.random.default_rng(0)
    X = [np.cumsum(rng.normal(size=(200, 4)) * 0.01, axis=0) for _ in range(5)]
    V = [np.gradient(x, axis=0) for x in X]
    R = [rng.normal(size=(200, 1)) for _ in range(5)]
    calls = 10000
    for name, m in (("GeoGMM K=4", GeoGMM(n_components=4).fit(X, V)),
                    ("ExtGMM K=4", ExtGMM(n_components=4).fit(X, V, features=R))):
        x, rho = X[0][10], R[0][10]

        t = _median(lambda m=m, x=x, rho=rho: [m.velocity(x, rho) for _ in range(calls)])
        per = t / calls * 1e6
        print(f"{name}.velocity: {per:.1f} µs per call  ({1000 / per:.1f}x the 1 ms budget)")


if __name__ == "__main__":
    main()
