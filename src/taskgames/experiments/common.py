"""Shared parts of the robot experiments: demonstrations from the loop, tables, output folders."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from taskgames.control.loop import ExecutionLog

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Demo:
    """One demonstration: states, features and measured velocities at a fixed rate.

    X : ndarray, shape (n, d); R : ndarray, shape (n, f); X_dot : ndarray, shape (n, d);
    t : ndarray, shape (n,)
    """

    t: np.ndarray
    X: np.ndarray
    R: np.ndarray
    X_dot: np.ndarray


def demo_from_log(execution: ExecutionLog, *, rate: float = 50.0, smooth: int = 5) -> Demo:
    """Resample an execution to ``rate`` Hz with velocities from the *measured* states.

    The velocity is the finite difference of the observed ξ (what a motion-capture system or the
    robot's encoders give a teacher), not the teacher's command; ``smooth`` samples of moving
    average take the physics jitter out.
    """
    a = execution.arrays()
    t, X, R = a["t"], a["xi"], a["rho"]
    if len(t) < 3:
        raise ValueError(f"a demonstration needs at least 3 control steps, got {len(t)}")
    step = max(1, int(round(1.0 / (rate * (t[1] - t[0])))))
    t, X, R = t[::step], X[::step], R[::step]
    if smooth > 1:
        kernel = np.ones(smooth) / smooth
        pad = smooth // 2
        Xp = np.pad(X, ((pad, pad), (0, 0)), mode="edge")
        X = np.column_stack([np.convolve(Xp[:, j], kernel, mode="valid")
                             for j in range(X.shape[1])])
    X_dot = np.gradient(X, t, axis=0)
    return Demo(t=t, X=X, R=R, X_dot=X_dot)


def stack(demos: list[Demo]) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    """Lists of X and X_dot per demo (the learners accept lists) and the stacked features."""
    return ([d.X for d in demos], [d.X_dot for d in demos],
            np.concatenate([d.R for d in demos]))


def output_dir(out: str | Path | None, name: str) -> Path:
    """``out`` or ``./experiments-out/<name>``, created."""
    path = Path(out) if out is not None else Path("experiments-out") / name
    path.mkdir(parents=True, exist_ok=True)
    return path


def print_table(title: str, columns: list[str], rows: list[list[str]]) -> None:
    """A rich table on the terminal (the experiments' CLI output)."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title)
    for c in columns:
        table.add_column(c)
    for r in rows:
        table.add_row(*[str(v) for v in r])
    Console().print(table)


def progress(description: str, total: int):
    """A rich progress bar context (``with progress(...) as advance: advance()``)."""
    from contextlib import contextmanager

    from rich.progress import Progress

    @contextmanager
    def _bar():
        with Progress(transient=True) as p:
            task = p.add_task(description, total=total)
            yield lambda: p.advance(task)

    return _bar()


def rollout_error(model, demos: list[Demo]) -> float:
    """Mean distance between the model's open-loop rollouts and the demonstrations.

    Each rollout starts at a demo's first state and integrates at the demo's rate, fed the
    demo's recorded features (open-loop replay); the error is the mean ‖ξ_model − ξ_demo‖ over
    all samples. A diverging model scores ``inf``.
    """
    errs = []
    for d in demos:
        dt = float(d.t[1] - d.t[0])
        n = len(d.t) - 1
        feats = d.R[:n] if getattr(model, "uses_features", False) else None
        with np.errstate(all="ignore"):
            traj = model.rollout(d.X[0], dt=dt, n_steps=n, features=feats)
        e = np.linalg.norm(traj - d.X, axis=1)
        errs.append(float(np.mean(e)) if np.all(np.isfinite(e)) else np.inf)
    return float(np.mean(errs))


def select_components(make, demos: list[Demo], candidates=(2, 3, 4)):
    """Fit ``make(k)`` (returns a fitted model) for each k; keep the best by rollout error.

    Model selection on the training demonstrations only. Returns (model, k, {k: error}).
    """
    scores, models = {}, {}
    for k in candidates:
        models[k] = make(k)
        scores[k] = rollout_error(models[k], demos)
    best = min(scores, key=scores.get)
    log.info("components by rollout error: %s -> %d", scores, best)
    return models[best], best, scores
