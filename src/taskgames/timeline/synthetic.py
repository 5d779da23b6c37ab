"""Scripted pour episodes with known ground truth, built directly as schema tables.

For tests and the query benchmark: no physics, every timing chosen. The script (times in s):

* 0 – 1: the mug rests on the table, the hand approaches;
* 1: the hand grasps the mug (contact and grip closed); 1 – 2 lift to 0.15 m above the table;
* 2 – 2.5: move above the pancake maker; 2.5 – 3.5 tilt 0 → ``tilt_deg`` about x, hold,
  4.5 – 5.5 tilt back (so with 60°, ``tilted(mug, 30°)`` holds on [3, 5]);
* particle k of the first ``n_pour`` leaves the mug at ``3.2 + k * pour_step`` and lands on the
  maker 0.3 s later (a round blob); the next ``n_spill`` leave at 4.0 + 0.05 j and land on the
  table at 4.4 (spill); the rest stay in the mug;
* 5.5 – 6 move back, 6 – 6.5 lower onto the table, 6.5 release; end at ``duration``.

Rows are written on change (a row whenever an object's state differs from its last row, and at
the first and last step), as the monitors do.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pyarrow as pa

from taskgames.record.schema import (
    CONTACT_SCHEMA,
    INPUT_SCHEMA,
    SCHEMA_VERSION,
    WORLD_SCHEMA,
)

TABLE_TOP = 0.75
MAKER_POS = np.array([0.0, 0.05, TABLE_TOP])
MUG_POS = np.array([-0.22, -0.12, TABLE_TOP])
ABOVE = np.array([0.0, 0.05, TABLE_TOP + 0.15])
PLATE = {"radius": 0.085, "top": 0.025, "rim_height": 0.01}
INNER = {"radius": 0.032, "bottom": 0.005, "top": 0.10}
R_P = 0.005


def _lerp(t, t0, t1, a, b):
    s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    return a + (b - a) * s[..., None] if np.ndim(a) else a + (b - a) * s


def mug_pose(t: np.ndarray, tilt_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mug position (n, 3), quaternion (n, 4) and tilt (n,) at times ``t`` of the script."""
    t = np.asarray(t, float)
    pos = np.repeat(MUG_POS[None], t.size, 0).astype(float)
    lifted = MUG_POS + [0, 0, 0.15]
    for t0, t1, a, b in ((1.0, 2.0, MUG_POS, lifted), (2.0, 2.5, lifted, ABOVE),
                         (5.5, 6.0, ABOVE, lifted), (6.0, 6.5, lifted, MUG_POS)):
        m = (t >= t0) & (t <= t1)
        pos[m] = _lerp(t[m], t0, t1, np.asarray(a, float), np.asarray(b, float))
    pos[(t > 2.5) & (t < 5.5)] = ABOVE
    top = math.radians(tilt_deg)
    ang = np.where(t < 4.0, _lerp(t, 2.5, 3.5, 0.0, top), _lerp(t, 4.5, 5.5, top, 0.0))
    quat = np.stack([np.cos(ang / 2), np.sin(ang / 2), 0 * ang, 0 * ang], 1)
    return pos, quat, ang


def _rot_x(ang: np.ndarray, v: np.ndarray) -> np.ndarray:
    c, s = np.cos(ang), np.sin(ang)
    v = np.broadcast_to(v, np.broadcast_shapes(np.shape(v), np.shape(c) + (3,)))
    return np.stack([v[..., 0], c * v[..., 1] - s * v[..., 2], s * v[..., 1] + c * v[..., 2]],
                    -1)


def _bbox_mug(pos, ang):
    half = 0.04 + 0.1 * np.abs(np.sin(ang))
    lo = pos + np.stack([-0.04 + 0 * ang, -half, -0.04 * np.abs(np.sin(ang))], 1)
    hi = pos + np.stack([0.04 + 0 * ang, half, 0.1 * np.cos(ang) + 0.04 * np.abs(np.sin(ang))],
                        1)
    return lo, hi


def scripted_pour(*, n_particles: int = 20, n_pour: int = 16, n_spill: int = 2,
                  tilt_deg: float = 60.0, pour_step: float = 0.05, rate: float = 100.0,
                  duration: float = 8.0, episode_id: str = "pour-000",
                  game: str = "pour-no-spill", condition: dict | None = None, trial: int = 0,
                  seed: int = 0) -> SimpleNamespace:
    """A scripted pour as ``SimpleNamespace(meta, world, contacts, inputs)`` (schema tables).

    Parameters
    ----------
    rate : float
        Logging steps per second (the monitors log every physics step; 100 keeps tests fast).
    tilt_deg : float
        Maximum tilt; 0 moves the particles without tilting (no ``pour`` is detected).
    """
    if n_pour + n_spill > n_particles:
        raise ValueError(f"n_pour + n_spill ({n_pour + n_spill}) exceeds n_particles "
                         f"({n_particles})")
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate
    t = np.round(np.arange(0.0, duration + dt / 2, dt), 9)
    n_t = t.size
    mpos, mquat, ang = mug_pose(t, tilt_deg)
    mlo, mhi = _bbox_mug(mpos, ang)
    names = [f"particle_{k:03d}" for k in range(n_particles)]
    # Particles at rest in the mug: a loose column inside the inner cylinder.
    k = np.arange(n_particles)
    local = np.stack([0.012 * np.cos(k * 2.4), 0.012 * np.sin(k * 2.4),
                      INNER["bottom"] + R_P + 0.006 * k], 1)
    local[:, 2] = np.minimum(local[:, 2], INNER["top"] - R_P)
    local[:, :2] += rng.normal(0, 5e-4, (n_particles, 2))
    leave = np.full(n_particles, np.inf)
    land = np.full(n_particles, np.inf)
    dest = np.zeros((n_particles, 3))
    leave[:n_pour] = 3.2 + pour_step * np.arange(n_pour)
    land[:n_pour] = leave[:n_pour] + 0.3
    j = np.arange(n_pour)
    r = 0.025 * np.sqrt((j + 0.5) / max(n_pour, 1))
    dest[:n_pour] = MAKER_POS + np.stack([r * np.cos(j * 2.39996), r * np.sin(j * 2.39996),
                                          PLATE["top"] + R_P + 0 * r], 1)
    s = np.arange(n_spill)
    leave[n_pour:n_pour + n_spill] = 4.0 + 0.05 * s
    land[n_pour:n_pour + n_spill] = 4.4
    dest[n_pour:n_pour + n_spill] = np.stack([-0.1 + 0 * s, -0.2 - 0.02 * s,
                                              TABLE_TOP + R_P + 0 * s], 1)
    inside = _rot_x(ang[:, None], local[None]) + mpos[:, None]  # (n_t, n_p, 3)
    # Out over the lower lip, straight down below the mug, then onto the destination.
    lip_local = np.array([0.0, -(INNER["radius"] + 0.013), INNER["top"] + 0.012])
    ppos = inside.copy()
    for p in range(n_particles):
        if not np.isfinite(leave[p]):
            continue
        il = int(np.searchsorted(t, leave[p] - 1e-9))
        lip = _rot_x(ang[il], lip_local) + mpos[il]
        below = np.array([lip[0], lip[1], min(lip[2], mlo[il, 2] - 0.015)])
        mid = leave[p] + 0.1
        leg1 = (t >= leave[p] - 1e-9) & (t < mid - 1e-9)
        leg2 = (t >= mid - 1e-9) & (t < land[p] - 1e-9)
        ppos[leg1, p] = _lerp(t[leg1], leave[p], mid, lip, below)
        ppos[leg2, p] = _lerp(t[leg2], mid, land[p], below, dest[p])
        ppos[t >= land[p] - 1e-9, p] = dest[p]
    # Hand: 6 cm behind the mug while holding it, approaching before, retreating after.
    hpos = mpos + [0, -0.06, 0.05]
    start = MUG_POS + [0, -0.25, 0.25]
    pre = t < 1.0
    hpos[pre] = _lerp(t[pre], 0.0, 1.0, start, MUG_POS + [0, -0.06, 0.05])
    post = t > 6.5
    hpos[post] = _lerp(t[post], 6.5, 7.5, MUG_POS + [0, -0.06, 0.05], start)
    hquat = np.tile([1.0, 0, 0, 0], (n_t, 1))
    objs = ["table", "pancake_maker", "mug", "hand", *names]
    n_o = len(objs)
    pos = np.zeros((n_t, n_o, 3))
    quat = np.zeros((n_t, n_o, 4))
    quat[..., 0] = 1
    lo = np.zeros((n_t, n_o, 3))
    hi = np.zeros((n_t, n_o, 3))
    pos[:, 0] = [0, 0, TABLE_TOP - 0.02]
    lo[:, 0], hi[:, 0] = [-0.6, -0.45, TABLE_TOP - 0.04], [0.6, 0.45, TABLE_TOP]
    pos[:, 1] = MAKER_POS
    lo[:, 1] = MAKER_POS + [-0.095, -0.095, 0]
    hi[:, 1] = MAKER_POS + [0.095, 0.095, PLATE["top"] + PLATE["rim_height"]]
    pos[:, 2], quat[:, 2], lo[:, 2], hi[:, 2] = mpos, mquat, mlo, mhi
    pos[:, 3], quat[:, 3] = hpos, hquat
    lo[:, 3], hi[:, 3] = hpos - 0.03, hpos + 0.03
    pos[:, 4:] = ppos
    lo[:, 4:], hi[:, 4:] = ppos - R_P, ppos + R_P
    vel = np.gradient(pos, t, axis=0)
    avel = np.zeros_like(vel)
    avel[:, 2, 0] = np.gradient(ang, t)
    world = _world_table(t, objs, pos, quat, vel, avel, lo, hi)
    contacts = _contacts(t, names, leave, land, n_pour, n_spill, duration)
    grip = np.where((t >= 1.0) & (t < 6.5), 1.0, 0.0)
    change = np.ones(n_t, bool)
    change[1:] = grip[1:] != grip[:-1]
    change[-1] = True
    inputs = pa.table({
        "time": t[change], "target_pos_x": hpos[change, 0], "target_pos_y": hpos[change, 1],
        "target_pos_z": hpos[change, 2], "target_quat_w": np.ones(change.sum()),
        "target_quat_x": np.zeros(change.sum()), "target_quat_y": np.zeros(change.sum()),
        "target_quat_z": np.zeros(change.sum()), "grip": grip[change],
    }).cast(INPUT_SCHEMA)
    objects = {
        "table": {"type": "furniture", "top": TABLE_TOP},
        "pancake_maker": {"type": "surface", "plate": dict(PLATE)},
        "mug": {"type": "container", "inner": dict(INNER), "opening_radius": INNER["radius"]},
        "hand": {"type": "hand"},
        "mix": {"type": "liquid", "members": names},
        **{n: {"type": "particle", "radius": R_P, "part_of": "mix"} for n in names},
    }
    meta = {
        "schema_version": SCHEMA_VERSION, "episode_id": episode_id, "game": game,
        "condition": condition if condition is not None else
        {"viscosity": 3, "container": "mug", "fill_level": None},
        "trial": trial, "player": "scripted", "seed": seed,
        "versions": {"taskgames": "synthetic"}, "model_xml": "", "timestep": dt,
        "tolerances": {}, "objects": objects, "t_begin": float(t[0]), "t_end": float(t[-1]),
        "status": "complete",
        "score": {"spilled": n_spill, "on_maker": n_pour,
                  "in_container": n_particles - n_pour - n_spill},
        "created": "2026-01-01T00:00:00Z",
    }
    return SimpleNamespace(meta=meta, world=world, contacts=contacts, inputs=inputs)


def _world_table(t, objs, pos, quat, vel, avel, lo, hi) -> pa.Table:
    n_t, n_o = pos.shape[:2]
    state = np.concatenate([pos, quat, vel, avel, lo, hi], axis=2)
    change = np.ones((n_t, n_o), bool)
    change[1:] = np.any(np.abs(state[1:] - state[:-1]) > 1e-9, axis=2)
    change[-1] = True
    ti, oi = np.nonzero(change)
    cols = {"time": t[ti]}
    names = ["pos_x", "pos_y", "pos_z", "quat_w", "quat_x", "quat_y", "quat_z", "lin_vel_x",
             "lin_vel_y", "lin_vel_z", "ang_vel_x", "ang_vel_y", "ang_vel_z", "bbox_min_x",
             "bbox_min_y", "bbox_min_z", "bbox_max_x", "bbox_max_y", "bbox_max_z"]
    for c, name in enumerate(names):
        cols[name] = state[ti, oi, c].astype(np.float32)
    obj = pa.DictionaryArray.from_arrays(pa.array(oi.astype(np.int32)), pa.array(objs))
    data = {"time": cols["time"], "obj": obj, **{k: cols[k] for k in names}}
    return pa.table(data).cast(WORLD_SCHEMA)


def _contacts(t, names, leave, land, n_pour, n_spill, duration) -> pa.Table:
    rows: list[tuple] = []

    def span(o1, o2, b, e, num=2, force=1.0):
        a, c = sorted((o1, o2))
        rows.append((b, a, c, num, force))
        if e < duration:
            rows.append((e, a, c, 0, 0.0))

    span("pancake_maker", "table", 0.0, duration + 1, 4, 10.0)
    span("mug", "table", 0.0, 1.05, 4, 3.0)
    span("mug", "table", 6.5, duration + 1, 4, 3.0)
    span("hand", "mug", 1.0, 6.5, 2, 5.0)
    for p, name in enumerate(names):
        span(name, "mug", 0.0, min(leave[p], duration + 1), 1, 0.01)
        if p < n_pour:
            span(name, "pancake_maker", land[p], duration + 1, 1, 0.01)
        elif p < n_pour + n_spill:
            span(name, "table", land[p], duration + 1, 1, 0.01)
    rows.sort(key=lambda r: r[0])
    n = len(rows)
    z = np.zeros(n, np.float32)
    o1 = pa.array([r[1] for r in rows]).dictionary_encode()
    o2 = pa.array([r[2] for r in rows]).dictionary_encode()
    f = np.array([r[4] for r in rows], np.float32)
    tbl = pa.table({"time": np.array([r[0] for r in rows]), "o1": o1, "o2": o2,
                    "num": np.array([r[3] for r in rows], np.int32),
                    "force_x": z, "force_y": z, "force_z": f, "torque_x": z, "torque_y": z,
                    "torque_z": z, "normal_x": z, "normal_y": z,
                    "normal_z": (f > 0).astype(np.float32)})
    return tbl.cast(CONTACT_SCHEMA)
