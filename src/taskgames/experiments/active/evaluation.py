"""The robot's evaluation pours in the situations of the condition space, each kept on disk
(named by a hash of the mixture, the situation and the settings) so that a killed run pours only
what is missing.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from taskgames.experiments.active.scoring import Key
from taskgames.experiments.game_demos import LearnedModels


@dataclass(frozen=True)
class Pour:
    """One evaluation pour of the robot (ExtGMM)."""

    key: Key
    poured: int
    spilled: int
    ended: str

    @property
    def error(self) -> int:
        """Poured minus the target of the situation ``key`` = (container, fill level, target)."""
        return self.poured - self.key[2]


def _pour_job(args) -> Pour:
    from taskgames.experiments.pour_amount_robot import pour_once

    model, key, kw = args
    o = pour_once(model, "ExtGMM", container=key[0], fill_level=key[1], target=key[2], **kw)
    return Pour(key=key, poured=int(o.poured), spilled=int(o.spilled), ended=o.ended)


def evaluate(models: LearnedModels, keys, *, seed: int, pool=None,
             max_duration: float = 9.0, cache_dir: Path | None = None) -> list[Pour]:
    """The arm pours once with the ExtGMM in every situation of ``keys``.

    ``seed`` places the particles (``seed + fill level``, as the pour-amount-robot
    experiment does); ``pool``: an executor for the pours (None: in this process);
    ``cache_dir``: pours already made there with the same model, situation and settings are
    read back instead of poured again (a killed run resumes where it was).
    """
    jobs = []
    for key in keys:
        c = key[0]
        if c not in models.ext:
            raise ValueError(f"no {c} demonstrations to learn from; the store needs pour-amount "
                             f"episodes with the {c}")
        jobs.append((models.ext[c], key, dict(
            start=models.start_state(c), features=models.features, bounds=models.bounds[c],
            feature_bounds=models.feature_bounds.get(c), max_duration=max_duration,
            seed=seed + key[1])))
    names = [_pour_name(*j) for j in jobs]
    done: dict[int, Pour] = {}
    if cache_dir is not None:
        for i, name in enumerate(names):
            f = cache_dir / name
            if f.exists():
                d = json.loads(f.read_text())
                done[i] = Pour(key=jobs[i][1], poured=d["poured"], spilled=d["spilled"],
                               ended=d["ended"])
    todo = [i for i in range(len(jobs)) if i not in done]
    mapped = (map if pool is None else pool.map)(_pour_job, [jobs[i] for i in todo])
    for i, p in zip(todo, mapped, strict=True):
        done[i] = p
        if cache_dir is not None:
            cache_dir.mkdir(parents=True, exist_ok=True)
            write_json(cache_dir / names[i], {"poured": p.poured, "spilled": p.spilled,
                                               "ended": p.ended, "situation": list(p.key)})
    return [done[i] for i in range(len(jobs))]


def _pour_name(model, key, kw) -> str:
    """File name of a pour: a hash of the mixture, the situation and the pour's settings."""
    h = hashlib.sha1()
    for a in (model.priors_, model.means_, model.covariances_):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    h.update(repr(key).encode())
    for k in sorted(kw):
        v = kw[k]
        if isinstance(v, tuple | list) and v and isinstance(v[0], np.ndarray):
            v = [np.asarray(x).tolist() for x in v]
        elif isinstance(v, np.ndarray):
            v = v.tolist()
        h.update(f"{k}={v!r};".encode())
    return f"{key[0]}-{key[1]}-{key[2]}-{h.hexdigest()[:16]}.json"


def write_json(path: Path, data: dict) -> None:
    """Write atomically: a killed run leaves the previous file whole."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as f:
        json.dump(data, f, indent=1)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
