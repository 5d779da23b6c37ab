"""GMR latency: taskgames.learn.GMR vs the `gmr` library, single point and 1000 points.

K = 2 and 8 components, 7-D input, 3-D output (the 1 kHz control-loop case). Prints medians
over repeats (each repeat times a loop of calls) and the ratio gmr / taskgames.

    .venv/bin/python benchmarks/gmr_speed.py [--repeats 7] [--timer wall|cpu] [--json]
"""

from __future__ import annotations

import argparse
import json
import time
import timeit

import numpy as np
from gmr import GMM

from taskgames.learn import GMR, fit_gmm
from taskgames.learn.threads import one_blas_thread

N_IN, N_OUT = 7, 3


TIMERS = {"wall": time.perf_counter, "cpu": time.process_time}
TIMER = time.perf_counter


def _median_time(fn, number: int, repeats: int) -> float:
    return float(np.median(timeit.repeat(fn, number=number, repeat=repeats, timer=TIMER))
                 / number)


def bench(K: int, repeats: int) -> dict:
    rng = np.random.default_rng(K)
    D = N_IN + N_OUT
    Y = rng.normal(size=(2000, D)) @ rng.normal(size=(D, D))
    pri, mu, cov = fit_gmm(Y, K, random_state=0)
    ours = GMR(pri, mu, cov, list(range(N_IN)), list(range(N_IN, D)))
    ref = GMM(n_components=K, priors=pri, means=mu, covariances=cov,
              random_state=np.random.RandomState(0))
    in_idx = np.arange(N_IN)
    x = Y[0, :N_IN].copy()
    Xb = Y[:1000, :N_IN].copy()
    # Same answers first: a speed comparison of different results means nothing.
    np.testing.assert_allclose(ours.predict_one(x), ref.predict(in_idx, x[None])[0], rtol=1e-6)
    np.testing.assert_allclose(ours.predict(Xb), ref.predict(in_idx, Xb), rtol=1e-6, atol=1e-9)
    res = {
        "K": K,
        "single_ours_us": _median_time(lambda: ours.predict_one(x), 2000, repeats) * 1e6,
        "single_gmr_us": _median_time(lambda: ref.predict(in_idx, x[None]), 200, repeats) * 1e6,
        "single_gmr_condition_us": _median_time(
            lambda: ref.condition(in_idx, x).to_mvn().mean, 100, repeats) * 1e6,
        "batch_ours_us": _median_time(lambda: ours.predict(Xb), 50, repeats) * 1e6,
        "batch_gmr_us": _median_time(lambda: ref.predict(in_idx, Xb), 10, repeats) * 1e6,
    }
    res["single_ratio"] = res["single_gmr_us"] / res["single_ours_us"]
    res["batch_ratio"] = res["batch_gmr_us"] / res["batch_ours_us"]
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--timer", choices=sorted(TIMERS), default="wall",
                    help="wall clock, or process CPU time (steadier on a loaded machine)")
    args = ap.parse_args()
    global TIMER
    TIMER = TIMERS[args.timer]
    # Both libraries get one BLAS thread: with a thread pool both slow down on a loaded machine.
    with one_blas_thread():
        rows = [bench(K, args.repeats) for K in (2, 8)]
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    print(f"GMR latency ({args.timer} time), {N_IN}-D in, {N_OUT}-D out, median of "
          f"{args.repeats} repeats")
    print(f"{'K':>2} | {'1 point: ours':>14} {'gmr':>10} {'ratio':>6} | "
          f"{'1000 points: ours':>18} {'gmr':>10} {'ratio':>6}")
    for r in rows:
        print(f"{r['K']:>2} | {r['single_ours_us']:11.1f} us {r['single_gmr_us']:7.1f} us "
              f"{r['single_ratio']:5.1f}x | {r['batch_ours_us']:15.1f} us "
              f"{r['batch_gmr_us']:7.1f} us {r['batch_ratio']:5.1f}x")
    for r in rows:
        print(f"K={r['K']}: gmr condition(...).to_mvn() for one point: "
              f"{r['single_gmr_condition_us']:.1f} us")


if __name__ == "__main__":
    main()
