"""Tiny episodes built inside the tests."""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from taskgames.record.meta import now_iso
from taskgames.record.schema import CONTACT_SCHEMA, INPUT_SCHEMA, SCHEMA_VERSION, WORLD_SCHEMA


def make_meta(**overrides):
    meta = {
        "schema_version": SCHEMA_VERSION,
        "episode_id": "ep-0",
        "game": "pour-no-spill",
        "condition": {"viscosity": 3, "container": "mug"},
        "trial": 0,
        "player": "scripted",
        "seed": 7,
        "versions": {"taskgames": "0.1.0"},
        "model_xml": "<mujoco/>",
        "timestep": 0.001,
        "tolerances": {"pos": 1e-4},
        "objects": {"mug": {"type": "container", "part_of": None},
                    "p0": {"type": "particle", "part_of": "mix"}},
        "t_begin": 0.0,
        "t_end": 0.2,
        "status": "complete",
        "score": {"spilled": 1, "on_maker": 5},
        "created": now_iso(),
    }
    meta.update(overrides)
    return meta


def make_world(n: int = 5, objects=("mug", "p0"), seed: int = 0) -> pa.Table:
    rng = np.random.default_rng(seed)
    rows = {name: [] for name in WORLD_SCHEMA.names}
    for i in range(n):
        for obj in objects:
            rows["time"].append(0.05 * i)
            rows["obj"].append(obj)
            for name in WORLD_SCHEMA.names[2:]:
                rows[name].append(float(rng.normal()))
    return pa.Table.from_pydict(rows, schema=WORLD_SCHEMA)


def make_contacts(n: int = 3) -> pa.Table:
    rows = {name: [] for name in CONTACT_SCHEMA.names}
    for i in range(n):
        rows["time"].append(0.05 * i)
        rows["o1"].append("mug")
        rows["o2"].append("p0")
        rows["num"].append(0 if i == n - 1 else 1)
        for name in CONTACT_SCHEMA.names[4:]:
            rows[name].append(0.0 if i == n - 1 else 0.5 * i)
    return pa.Table.from_pydict(rows, schema=CONTACT_SCHEMA)


def make_inputs(n: int = 4) -> pa.Table:
    rows = {name: [0.1 * i for i in range(n)] for name in INPUT_SCHEMA.names}
    return pa.Table.from_pydict(rows, schema=INPUT_SCHEMA)


