"""Thresholds of the fluents and events (SI units: metres, seconds, radians)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from taskgames.timeline.intervals import DEFAULT_EPS


@dataclass(frozen=True)
class TimelineConfig:
    """Every threshold the timelines use; docs/timelines.md explains each.

    Parameters
    ----------
    eps : float
        Time tolerance of the interval relations (s).
    above_tol : float
        ``above(O1, O2)``: O1's bbox bottom may be this far below O2's bbox top (m).
    container_radial, container_bottom, container_top : float
        ``in(P, Container)`` margins around the inner cylinder (m): radius + radial, from
        bottom - bottom to top + top, in the container's body frame.
    plate_radial, plate_below, plate_above : float
        ``in(P, Maker)``: within plate radius + radial and from plate top - below to plate top
        + above (m), body frame.
    in_resolution : float
        ``in`` is tested at most once per this many seconds (the first logged time in each
        cell), which moves its interval ends by less than this (s); on-change logging moves them
        more (docs/timelines.md: up to ~20 ms in all). 0 tests every logged time.
    table_band : float
        ``in(P, table)``: particle centre at most this far above the table top and inside the
        table's bbox, and in no container or plate (m).
    in_merge_gap, contact_merge_gap, above_merge_gap : float
        Gaps (s) that are closed when coalescing (jitter at a boundary).
    held_grip, held_merge_gap, held_min_duration : float
        ``held(Hand, Obj)``: contact while the grip command is >= held_grip.
    moving_speed, moving_ang_speed, moving_merge_gap, moving_min_duration : float
        ``moving(Obj)``: speed (m/s) or angular speed (rad/s) above these.
    pour_min_tilt : float
        A particle leaving a container counts for ``pour`` only if the container is tilted
        more than this (rad) when it leaves.
    event_gap : float
        Transfers of particles closer than this (s) belong to one pour/spill event.
    pour_angle : float
        The tilt (rad) of the paper's data selection (30 degrees), used by the statistics.
    """

    eps: float = DEFAULT_EPS
    above_tol: float = 0.005
    container_radial: float = 1e-3
    container_bottom: float = 5e-3
    container_top: float = 2e-3
    plate_radial: float = 2e-3
    plate_below: float = 5e-3
    plate_above: float = 0.06
    table_band: float = 0.03
    in_resolution: float = 0.005
    in_merge_gap: float = 0.05
    contact_merge_gap: float = 0.05
    above_merge_gap: float = 0.05
    held_grip: float = 0.5
    held_merge_gap: float = 0.1
    held_min_duration: float = 0.1
    moving_speed: float = 0.02
    moving_ang_speed: float = 0.3
    moving_merge_gap: float = 0.1
    moving_min_duration: float = 0.05
    pour_min_tilt: float = math.radians(15)
    event_gap: float = 0.5
    pour_angle: float = math.pi / 6

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not v >= 0:
                raise ValueError(f"TimelineConfig.{f.name} must be a number >= 0, got {v!r}")
