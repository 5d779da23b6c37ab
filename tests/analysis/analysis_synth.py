"""Synthetic per-episode tables and trajectory segments with planted effects (tests only)."""

from __future__ import annotations

import numpy as np
import pyarrow as pa


def pour_path(height: float, n: int, *, rng=None, noise: float = 0.0) -> np.ndarray:
    """A pick-lift-move-pour-return path of the mug, shape (n, 3); `height` is the pour height."""
    s = np.linspace(0.0, 1.0, n)
    x = 0.3 * np.sin(np.pi * s)            # out to the maker and back
    y = 0.05 * np.sin(2 * np.pi * s)
    z = 0.75 + height * np.sin(np.pi * s) ** 2
    p = np.column_stack([x, y, z])
    if rng is not None and noise:
        p = p + rng.normal(0.0, noise, p.shape)
    return p


def segments(rng, heights=(0.05, 0.15, 0.30), per_cluster: int = 5, noise: float = 0.002):
    """(episode_id, times, positions) segments in len(heights) planted clusters.

    Each trajectory has its own duration (time-stretched), sampled irregularly as on-change
    logging would. Returns (segments, true_labels).
    """
    segs, labels = [], []
    for c, h in enumerate(heights):
        for i in range(per_cluster):
            duration = rng.uniform(2.0, 6.0)
            n = int(rng.integers(60, 160))
            t = np.sort(np.concatenate([[0.0, duration], rng.uniform(0, duration, n - 2)]))
            s = t / duration
            warp = s ** rng.uniform(0.7, 1.4)  # non-uniform speed along the same path
            base = pour_path(h, 400)
            pos = np.column_stack([np.interp(warp, np.linspace(0, 1, 400), base[:, d])
                                   for d in range(3)])
            pos = pos + rng.normal(0.0, noise, pos.shape)
            segs.append((f"ep-{c}-{i}", t + 10.0 * c, pos))
            labels.append(c)
    return segs, np.array(labels)


def stats_table(rng, *, trials: int = 10, amount_trials: int = 10, effects: bool = True,
                player: str = "scripted") -> pa.Table:
    """A stats table with both games; with `effects`, the paper's trends are planted."""
    e = 1.0 if effects else 0.0
    rows = []
    k = 0
    for v in range(1, 9):
        for tr in range(trials):
            p_spill = 0.95 - e * 0.11 * (v - 1) if effects else 0.5
            spilled = int(rng.poisson(6)) + 1 if rng.random() < p_spill else 0
            rows.append(dict(
                episode_id=f"ns-{k:03d}", game="pour-no-spill", trial=(v - 1) * trials + tr,
                viscosity=v, container=None, fill_level=None, spilled=spilled,
                on_maker=int(rng.integers(30, 50)), left_in_container=int(rng.integers(0, 5)),
                pancake_formed=bool(rng.random() < 0.8), roundness=float(rng.uniform(0.5, 1)),
                time_above_target=float(rng.uniform(2, 6)),
                pour_height_mean=0.10 + e * 0.01 * v - e * 0.002 * tr + rng.normal(0, 0.01),
                pour_angle_mean=70 + e * 2.0 * v + rng.normal(0, 4),
                tilt_duration=4.0 - e * 0.1 * tr + rng.normal(0, 0.3),
                player=f"{player}-{k % 3}",
            ))
            k += 1
    for cont in ("mug", "bottle"):
        for f in range(1, 5):
            for tr in range(amount_trials):
                sign = 1 if cont == "mug" else -1
                rows.append(dict(
                    episode_id=f"am-{k:03d}", game="pour-amount", trial=tr, viscosity=None,
                    container=cont, fill_level=f, spilled=int(rng.integers(0, 2)),
                    on_maker=int(round(20 + rng.normal(0, 2))),
                    left_in_container=int(f * 20 - 20), pancake_formed=True,
                    roundness=float(rng.uniform(0.5, 1)),
                    time_above_target=float(rng.uniform(2, 6)),
                    pour_height_mean=0.15 - e * 0.015 * f + rng.normal(0, 0.008),
                    pour_angle_mean=80 + e * sign * 5 * f + rng.normal(0, 3),
                    tilt_duration=(2.0 + (1.5 * e if cont == "bottle" else 0.0)
                                   + rng.normal(0, 0.3)),
                    player=f"noisy-{k % 2}",
                ))
                k += 1
    return pa.Table.from_pylist(rows)
