"""Settings of the game server, checked before anything listens."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from taskgames.web.guard import HEADER_TIMEOUT

if TYPE_CHECKING:
    from taskgames.record.study import Study


@dataclass(frozen=True)
class ServerConfig:
    """Settings of a game server (see :func:`create_app` for their meaning)."""

    game: str = "pour-no-spill"
    store: str = "episodes"
    fps: float = 30.0
    n_trials: int | None = None
    trial_time_limit: float = 180.0
    max_players: int = 8
    max_waiting: int = 64
    """Arrivals beyond ``max_players`` that wait in line (web.queue); more are refused (1013)."""
    rate: float = 120.0
    burst: float = 120.0
    flood_close: int = 2000
    max_errors: int = 50
    max_events: int = 256
    send_queue: int = 4
    send_timeout: float = 5.0
    idle_timeout: float = 900.0
    seed: int | None = None
    public_hosts: tuple[str, ...] = ()
    max_per_address: int = 2
    limit_loopback: bool = False
    consent_timeout: float = 30.0
    abandoned_quota: int = 3
    min_free_bytes: int = 1 << 30
    header_timeout: float = HEADER_TIMEOUT
    study: Study | None = None
    """The study served (``--study``); None: ``game`` as a one-game study for participants who
    arrive with an id, and anonymous sessions for visitors without one."""
    admin_token: str | None = field(default=None, repr=False)
    """The token of ``/admin``; None: the admin page is off."""
    enrol_quota: int = 20
    """New study participants one client address may enrol per server run (loopback clients
    are not limited unless ``limit_loopback``)."""
    practice_time_limit: float = 60.0
    """Seconds of simulated time a practice trial may last (a short first trial)."""
    workers: int = 0
    """Worker processes the trials play in (``web.pool``); 0: in threads of the server process
    (``taskgames play`` defaults to one per core)."""
    ray: str | None = None
    """Play the trials in Ray actors on the cluster at this address (``"auto"``, ``host:port``,
    ``"local"``; ``web.ray_sessions``) instead; ``workers`` actors (0: one per CPU of the
    cluster)."""


def check_limits(c: ServerConfig) -> None:
    """Refuse limits that would switch a guard off or make no sense, naming the field."""
    for name in ("consent_timeout", "idle_timeout", "header_timeout", "send_timeout",
                 "practice_time_limit"):
        v = getattr(c, name)
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive number of seconds, got {v!r}")
    for name, lo in (("max_players", 1), ("max_waiting", 0), ("max_per_address", 1),
                     ("workers", 0),
                     ("abandoned_quota", 0),
                     ("enrol_quota", 0), ("min_free_bytes", 0)):
        v = getattr(c, name)
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
    if c.admin_token is not None and (not isinstance(c.admin_token, str)
                                      or len(c.admin_token) < 16):
        raise ValueError("admin_token must be at least 16 characters (python -c 'import "
                         "secrets; print(secrets.token_urlsafe(24))')")
    if c.ray is not None and (not isinstance(c.ray, str) or not c.ray.strip()):
        raise ValueError(f"ray must be a Ray address (auto, local or host:port), got {c.ray!r}")
    if isinstance(c.public_hosts, str):
        raise ValueError(f"public_hosts must be a list of names, got the string "
                         f"{c.public_hosts!r}; pass [{c.public_hosts!r}]")
