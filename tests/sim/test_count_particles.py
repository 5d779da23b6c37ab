"""The compiled particle count gives the numpy expressions' counts (issue 15)."""

from __future__ import annotations

import mujoco
import numpy as np

from taskgames.sim.containers import CONTAINERS
from taskgames.sim.kitchen import CONTAINER_POS, MAKER_POS, Maker, count_particles


def _numpy_counts(positions, c_pos, c_quat, container, maker):
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, np.asarray(c_quat, float))
    local = (positions - c_pos) @ rot.reshape(3, 3)
    inner = container.geometry()["inner"]
    in_c = (np.hypot(local[:, 0], local[:, 1]) <= inner["radius"] + 1e-3) & (
        local[:, 2] >= inner["bottom"] - 5e-3) & (local[:, 2] <= inner["top"] + 2e-3)
    d = positions - MAKER_POS
    on_m = (np.hypot(d[:, 0], d[:, 1]) <= maker.plate_radius + 2e-3) & (
        d[:, 2] >= maker.plate_top - 5e-3) & (d[:, 2] <= maker.plate_top + 0.06) & ~in_c
    return {"on_maker": int(on_m.sum()), "in_container": int(in_c.sum()),
            "spilled": int((~in_c & ~on_m).sum())}


def test_counts_equal_the_numpy_expressions_near_every_boundary():
    rng = np.random.default_rng(11)
    maker = Maker()
    for name, container in CONTAINERS.items():
        for trial in range(40):
            c_quat = rng.normal(size=4) if trial % 2 else np.array([1.0, 0, 0, 0])
            c_quat /= np.linalg.norm(c_quat)
            # The container over the maker half of the time, so both regions overlap.
            c_pos = (MAKER_POS if trial % 4 < 2 else CONTAINER_POS) + rng.normal(0, 0.01, 3)
            centre = MAKER_POS if trial % 3 else c_pos
            pts = centre + rng.uniform(-0.12, 0.12, size=(300, 3))
            got = count_particles(pts, c_pos, c_quat, container, maker)
            assert got == _numpy_counts(pts, c_pos, c_quat, container, maker), (name, trial)
        assert count_particles(np.zeros((0, 3)), c_pos, c_quat, container, maker) == {
            "on_maker": 0, "in_container": 0, "spilled": 0}
