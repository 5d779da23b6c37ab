"""The world monitor: ⟨time, obj, pos, quat, lin_vel, ang_vel, bbox⟩ of every object, on change."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import mujoco
import numpy as np
import pyarrow as pa

from taskgames.record.bbox import ObjectBoxes, contiguous_index
from taskgames.record.kernels import world_sample, world_states
from taskgames.record.objects import resolve_objects
from taskgames.record.onchange import DeadBand, quanta, quantise
from taskgames.record.schema import WORLD_SCHEMA
from taskgames.record.tolerances import resolve_tolerances

_KEYS = ("pos", "quat", "lin_vel", "ang_vel", "bbox")
_WIDTH = {"pos": 3, "quat": 4, "lin_vel": 3, "ang_vel": 3, "bbox": 6}


def names_array(codes: np.ndarray, names: Sequence[str]) -> pa.DictionaryArray:
    """Object names as a dictionary array (indices into ``names``)."""
    return pa.DictionaryArray.from_arrays(pa.array(codes, pa.int32()),
                                          pa.array(list(names), pa.string()))


class WorldMonitor:
    """Logs the state of every object of a MuJoCo model whenever it changed.

    An object is a named direct child of the world body with its subtree (or as given by
    ``objects``). Its ``pos``/``quat`` are those of its root body (``xpos``/``xquat``); its
    ``lin_vel`` is the world-frame linear velocity of the root body's origin and ``ang_vel`` the
    world-frame angular velocity (what ``mj_objectVelocity(..., mjOBJ_BODY, id, flg_local=0)``
    returns, computed from ``cvel`` and ``subtree_com``); ``bbox`` is the world-axis-aligned box
    over all geoms of the object.

    :meth:`sample` only copies MuJoCo's arrays into a chunk buffer; the math and the on-change
    selection run vectorised when a chunk is full (:meth:`flush`).

    Parameters
    ----------
    model : mujoco.MjModel
    objects : dict name -> list of body names, optional
        Explicit objects; the first body is the root. Default: named top-level bodies.
    tolerances : dict, optional
        Overrides of ``DEFAULT_TOLERANCES`` for ``pos``, ``quat``, ``lin_vel``, ``ang_vel``,
        ``bbox`` (SI units).
    chunk : int, optional
        Samples buffered before a flush; default: as many as fit in about 4 MB (at most 250),
        since buffers that stay in the CPU cache are much cheaper to fill.
    """

    def __init__(self, model: mujoco.MjModel, *, objects: Mapping[str, Sequence[str]] | None
                 = None, tolerances: Mapping[str, float] | None = None,
                 chunk: int | None = None):
        if chunk is not None and chunk < 1:
            raise ValueError(f"chunk must be >= 1 sample, got {chunk!r}")
        self.objects = resolve_objects(model, objects)
        self.tolerances = resolve_tolerances(tolerances, _KEYS)
        n = len(self.objects)
        roots = self.objects.roots
        bodies = np.flatnonzero(self.objects.body_object >= 0)
        used = np.r_[bodies, roots, model.body_rootid[roots]]
        self._lo = int(used.min()) if used.size else 0
        self._hi = int(used.max()) + 1 if used.size else 0
        nb = self._hi - self._lo
        self._roots = contiguous_index(roots - self._lo)
        self._root_ids = (roots - self._lo).astype(np.int64)
        # The velocity of the root's origin needs a lever arm from the tree's centre of mass,
        # which is zero for a one-body tree with its centre of mass at its origin (a particle).
        one_body = np.bincount(model.body_rootid, minlength=model.nbody)[roots] == 1
        at_origin = ~np.any(model.body_ipos[roots] != 0, axis=1)
        arm = np.flatnonzero(~(one_body & at_origin & (model.body_rootid[roots] == roots)))
        self._arm_obj = arm.astype(np.int64)
        self._arm_body = (roots[arm] - self._lo).astype(np.int64)
        self._arm_tree = (model.body_rootid[roots[arm]] - self._lo).astype(np.int64)
        self._boxes = ObjectBoxes(model, self.objects, body_offset=self._lo)
        if chunk is None:
            chunk = int(np.clip(2**22 // max(1, nb * 16 * 8), 16, 250))
        self._cap = chunk
        self._n = 0
        self._t = np.empty(chunk)
        self._xpos = np.empty((chunk, nb, 3))
        self._xquat = np.empty((chunk, nb, 4))
        self._cvel = np.empty((chunk, nb, 6))
        self._com = np.empty((chunk, nb, 3))
        tol = np.concatenate([np.full(_WIDTH[k], self.tolerances[k]) for k in _KEYS])
        self._quanta = quanta(tol)
        self._band = DeadBand(tol - self._quanta / 2, n)
        self._rows_t: list[np.ndarray] = []
        self._rows_o: list[np.ndarray] = []
        self._rows_x: list[np.ndarray] = []
        self._last_t = None
        self._last_x = None
        self._last_row_t = np.full(n, -np.inf)
        self._data: mujoco.MjData | None = None
        self.samples = 0

    def __getstate__(self) -> dict:
        # The views into an MjData's memory would unpickle as copies that no longer follow
        # it: they are left out and made again at the next sample.
        state = dict(self.__dict__)
        for name in ('_data', '_src'):
            state.pop(name, None)
        state["_data"] = None
        return state

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the monitored objects, in the order of their rows in the world states."""
        return self.objects.names

    def sample(self, data: mujoco.MjData) -> None:
        """Record the current state (call after every ``mj_step``; one compiled copy)."""
        i = self._n
        if i == self._cap:
            self.flush()
            i = 0
        if data is not self._data:
            # Views into MjData's own buffers, which live as long as ``data`` (kept here):
            # slicing them anew at every step costs more than the copies.
            lo, hi = self._lo, self._hi
            self._src = (data.xpos[lo:hi], data.xquat[lo:hi], data.cvel[lo:hi],
                         data.subtree_com[lo:hi])
            self._data = data
        xpos, xquat, cvel, com = self._src
        world_sample(i, data.time, xpos, xquat, cvel, com, self._t, self._xpos, self._xquat,
                     self._cvel, self._com)
        self._n = i + 1

    def states(self, k: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The buffered samples as (time (T,), states (T, n_objects, 19) float32), columns in
        WORLD_SCHEMA order after ``obj``.
        """
        k = self._n if k is None else k
        X = np.empty((k, len(self.names), 19), np.float32)
        # Compiled loops over the chunk (the floats of the numpy expressions they replace: see
        # tests/record/test_monitor_speedups.py); cvel is the spatial velocity at the subtree
        # centre of mass of the body's tree.
        world_states(k, self._xpos, self._xquat, self._cvel, self._com, self._root_ids,
                     self._arm_obj, self._arm_body, self._arm_tree, X)
        self._boxes.fill_states(k, X, self._xpos, self._xquat, self._root_ids)
        return self._t[:k].copy(), X

    def flush(self) -> None:
        """Select the changed samples of the buffered chunk and keep them as rows."""
        k = self._n
        if k == 0:
            return
        t, X = self.states(k)
        keep = self._band.select(X)
        ti, oi = np.nonzero(keep)
        if ti.size:
            self._rows_t.append(t[ti])
            self._rows_o.append(oi.astype(np.int32))
            # Component-major per chunk (small, cache-resident transposes): columns at the end.
            self._rows_x.append(np.ascontiguousarray(quantise(X[ti, oi], self._quanta).T))
            self._last_row_t[oi] = t[ti]
        self._last_t = t[-1]
        self._last_x = X[-1]
        self.samples += k
        self._n = 0

    def table(self) -> pa.Table:
        """All rows so far, plus a last row for every object at the last sample, as a
        ``WORLD_SCHEMA`` table sorted by time.
        """
        self.flush()
        ts, os_, xs = list(self._rows_t), list(self._rows_o), list(self._rows_x)
        if self._last_t is not None:
            closing = np.flatnonzero(self._last_row_t < self._last_t)
            if closing.size:
                ts.append(np.full(closing.size, self._last_t))
                os_.append(closing.astype(np.int32))
                xs.append(np.ascontiguousarray(quantise(self._last_x[closing], self._quanta).T))
        if not ts:
            return WORLD_SCHEMA.empty_table()
        t = np.concatenate(ts)
        o = np.concatenate(os_)
        x = np.concatenate(xs, axis=1)
        cols = [pa.array(t), names_array(o, self.names)]
        cols += [pa.array(col) for col in x]
        return pa.Table.from_arrays(cols, schema=WORLD_SCHEMA)
