"""Timelines + knowledge base: build and load times, and latency of the paper's three queries,
side by side with a naive scan of the raw states in Python.

    .venv/bin/python benchmarks/query_speed.py                  # 80 synthetic episodes
    .venv/bin/python benchmarks/query_speed.py --store episodes/ --where game=pour-no-spill

Synthetic episodes: 200 particles, 10 s, logged on change at --rate steps per second (the
scripted pour of taskgames.timeline.synthetic). Goal: build + load < 2 s per 80 episodes, each
query < 100 ms. Latencies are medians over --repeat runs; "prolog" counts the answers inside
Prolog, "answers" also converts them to Python.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from taskgames.kb import PAPER_QUERIES, POUR_RULE, KnowledgeBase
from taskgames.timeline import Timeline
from taskgames.timeline.store import iter_store
from taskgames.timeline.synthetic import scripted_pour


def synthetic_one(i: int, particles: int, rate: float):
    """Synthetic episode number ``i`` (``syn-{i:03d}``): pour amount, spill, tilt and viscosity
    vary with ``i``; the same ``i`` always gives the same episode."""
    n_pour = int(particles * (0.55 + 0.3 * (i % 5) / 4))
    n_spill = (i * 7) % 12
    return scripted_pour(
        n_particles=particles, n_pour=n_pour, n_spill=n_spill, pour_step=1.2 / n_pour,
        duration=10.0, rate=rate, episode_id=f"syn-{i:03d}", trial=i % 10, seed=i,
        tilt_deg=45 + 3 * (i % 8),
        condition={"viscosity": 1 + i % 8, "container": "mug", "fill_level": None})


def synthetic(n: int, particles: int, rate: float) -> list:
    return [synthetic_one(i, particles, rate) for i in range(n)]


def median_time(fn, repeat: int) -> tuple[float, object]:
    """Median CPU seconds of this process (Prolog runs in it too) and the last result.

    CPU time, not wall time: the shared machine is often oversubscribed, and the wall clock
    then measures the other jobs (both are printed for the build and the load)."""
    times, out = [], None
    for _ in range(repeat):
        t0 = time.process_time()
        out = fn()
        times.append(time.process_time() - t0)
    return statistics.median(times), out


# --- naive scans of the raw states (what one writes without timelines) -----------------------

def _rows(ep, name):
    w = ep.world
    obj = np.array(w.column("obj").to_pylist())
    m = obj == name
    get = lambda c: w.column(c).to_numpy()[m]  # noqa: E731
    return {"time": get("time"), "pos": np.stack([get(f"pos_{a}") for a in "xyz"], 1),
            "quat": np.stack([get(f"quat_{a}") for a in "wxyz"], 1),
            "lo": np.stack([get(f"bbox_min_{a}") for a in "xyz"], 1),
            "hi": np.stack([get(f"bbox_max_{a}") for a in "xyz"], 1), "all": m}


def naive_iii_c(episodes) -> set:
    """Particles in the container at the first state and on the maker at the last."""
    found = set()
    for ep in episodes:
        w = ep.world
        objs = w.column("obj").to_pylist()
        t = w.column("time").to_pylist()
        xs, ys, zs = (w.column(f"pos_{a}").to_pylist() for a in "xyz")
        first, last = {}, {}
        for i, o in enumerate(objs):
            first.setdefault(o, i)
            last[o] = i
        geo = ep.meta["objects"]
        mug, maker = first["mug"], last["pancake_maker"]
        inner, plate = geo["mug"]["inner"], geo["pancake_maker"]["plate"]
        for name, o in geo.items():
            if o.get("type") != "particle" or name not in first:
                continue
            i, j = first[name], last[name]
            dx, dy, dz = xs[i] - xs[mug], ys[i] - ys[mug], zs[i] - zs[mug]
            in_mug = math.hypot(dx, dy) <= inner["radius"] and 0 <= dz <= inner["top"] + 0.01
            ex, ey, ez = xs[j] - xs[maker], ys[j] - ys[maker], zs[j] - zs[maker]
            on = math.hypot(ex, ey) <= plate["radius"] and ez <= plate["top"] + 0.06
            if in_mug and on and t[j] >= t[i]:
                found.add(("mug", "pancake_maker"))
    return found


def naive_iii_d(episodes) -> int:
    """Scan contact rows for (hand, mug), then the mug's rows inside those intervals."""
    n = 0
    for ep in episodes:
        c = ep.contacts
        o1, o2 = c.column("o1").to_pylist(), c.column("o2").to_pylist()
        t, num = c.column("time").to_pylist(), c.column("num").to_pylist()
        ivs, start = [], None
        for a, b, ti, k in zip(o1, o2, t, num, strict=True):
            if {a, b} == {"hand", "mug"}:
                if k > 0 and start is None:
                    start = ti
                elif k == 0 and start is not None:
                    ivs.append((start, ti))
                    start = None
        if start is not None:
            ivs.append((start, ep.meta["t_end"]))
        r = _rows(ep, "mug")
        for b, e in ivs:
            m = (r["time"] >= b) & (r["time"] < e)
            poses = [(p.tolist(), q.tolist()) for p, q in zip(r["pos"][m], r["quat"][m],
                                                              strict=True)]
            n += len(poses)
    return n


def naive_iv_a(episodes) -> int:
    """Walk the mug's rows, hold the maker's bbox, keep rows tilted > 30° and above."""
    n = 0
    for ep in episodes:
        mug, mk = _rows(ep, "mug"), _rows(ep, "pancake_maker")
        j = 0
        for i, t in enumerate(mug["time"].tolist()):
            while j + 1 < len(mk["time"]) and mk["time"][j + 1] <= t:
                j += 1
            w, x, y, z = mug["quat"][i].tolist()
            tilt = math.acos(max(-1.0, min(1.0, 1 - 2 * (x * x + y * y))))
            lo, hi, mlo, mhi = mug["lo"][i], mug["hi"][i], mk["lo"][j], mk["hi"][j]
            above = (lo[2] >= mhi[2] - 0.005 and lo[0] <= mhi[0] and mlo[0] <= hi[0]
                     and lo[1] <= mhi[1] and mlo[1] <= hi[1])
            if tilt > math.pi / 6 and above:
                n += 1
    return n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=80)
    ap.add_argument("--particles", type=int, default=200)
    ap.add_argument("--rate", type=float, default=100.0, help="logged steps per second")
    ap.add_argument("--store", help="use the episodes of this store instead of synthetic ones")
    ap.add_argument("--where", action="append", default=[], help="k=v filter for --store")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    if args.store:
        where = dict(kv.split("=", 1) for kv in args.where)
        episodes = list(iter_store(args.store, where))
        source = f"store {args.store} ({len(episodes)} episodes)"
    else:
        t0 = time.perf_counter()
        episodes = synthetic(args.episodes, args.particles, args.rate)
        source = (f"{args.episodes} synthetic episodes, {args.particles} particles, 10 s at "
                  f"{args.rate:g} Hz (generated in {time.perf_counter() - t0:.1f} s)")
    import os

    rows = sum(ep.world.num_rows for ep in episodes)
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"{source}: {rows} world rows, "
          f"{sum(ep.contacts.num_rows for ep in episodes)} contact rows")

    t0 = time.perf_counter()
    KnowledgeBase([], isolated=False)  # start SWI-Prolog once per process, not per KB
    print(f"engine start {time.perf_counter() - t0:.3f} s (once per process)")
    w0, c0 = time.perf_counter(), time.process_time()
    timelines = [Timeline.from_episode(ep) for ep in episodes]
    w1, c1 = time.perf_counter(), time.process_time()
    # In-process: process_time() below then counts the Prolog work too (a worker process
    # would hide it; benchmarks/kb_scale.py measures the isolated path with the worker CPU).
    kb = KnowledgeBase(timelines, rules=[POUR_RULE], isolated=False)
    w2, c2 = time.perf_counter(), time.process_time()
    print(f"build timelines {c1 - c0:.3f} s CPU ({w1 - w0:.3f} s wall), load KB "
          f"{c2 - c1:.3f} s CPU ({w2 - w1:.3f} s wall, {kb.n_facts} facts); "
          f"build + load {c2 - c0:.3f} s CPU (goal < 2 s)")

    naive = {"III-C": lambda: naive_iii_c(episodes), "III-D": lambda: naive_iii_d(episodes),
             "IV-A": lambda: naive_iv_a(episodes)}
    print("median CPU ms; prolog: answers counted in Prolog, answers: also sent to Python")
    print(f"{'query':6} {'answers':>8} {'prolog ms':>10} {'answers ms':>11} {'naive ms':>9} "
          f"{'naive/prolog':>13}")
    for name, goal in PAPER_QUERIES.items():
        counted = f"aggregate_all(count, ({goal}), N)"
        t_pl, res = median_time(lambda g=counted: kb.query(g, timeout=60), args.repeat)
        t_py, ans = median_time(lambda g=goal: kb.query(g, timeout=60), args.repeat)
        t_nv, _ = median_time(naive[name], 1)
        print(f"{name:6} {res[0]['N']:>8} {t_pl * 1e3:>10.1f} {t_py * 1e3:>11.1f} "
              f"{t_nv * 1e3:>9.1f} {t_nv / t_pl:>12.1f}x")


if __name__ == "__main__":
    main()
