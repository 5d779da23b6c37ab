"""Change thresholds of the monitors, in SI units."""

from __future__ import annotations

from collections.abc import Mapping

DEFAULT_TOLERANCES: dict[str, float] = {
    "pos": 1e-4,  # m
    "quat": 1e-3,  # unit quaternion component (a rotation of at most 0.23 degree)
    "lin_vel": 1e-2,  # m/s
    "ang_vel": 1e-2,  # rad/s
    "bbox": 1e-4,  # m, both corners
    "force": 0.05,  # N
    "torque": 5e-3,  # N m
    "normal": 0.05,  # unit vector component
    "target_pos": 1e-4,  # m
    "target_quat": 1e-3,
    "grip": 1e-3,  # 0 open .. 1 closed
}
"""A row is written when some value moved by more than its tolerance (see docs/episodes.md)."""


def resolve_tolerances(tolerances: Mapping[str, float] | None, keys: tuple[str, ...]
                       ) -> dict[str, float]:
    """The tolerances for ``keys``: the defaults overridden by ``tolerances``."""
    out = {k: DEFAULT_TOLERANCES[k] for k in keys}
    for key, value in (tolerances or {}).items():
        if key not in DEFAULT_TOLERANCES:
            raise ValueError(f"unknown tolerance {key!r}; known are {list(DEFAULT_TOLERANCES)}")
        if key not in out:
            continue
        if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0:
            raise ValueError(f"tolerance {key!r} must be a number >= 0 (SI units), got {value!r}")
        out[key] = float(value)
    return out
