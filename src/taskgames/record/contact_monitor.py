"""The contact monitor: ⟨time, o1, o2, num, force, torque, normal⟩ per object pair, on change."""

from __future__ import annotations

import fnmatch
from collections.abc import Mapping, Sequence

import mujoco
import numpy as np
import pyarrow as pa

from taskgames.record.contact_forces import contact_frame_forces
from taskgames.record.objects import resolve_objects, sorted_by_name
from taskgames.record.onchange import CellGrid
from taskgames.record.schema import CONTACT_SCHEMA
from taskgames.record.tolerances import resolve_tolerances
from taskgames.record.world_monitor import names_array

_KEYS = ("force", "torque", "normal")


class ContactMonitor:
    """Logs, per pair of objects in contact, the summed contact force, torque and normal.

    Objects are as for :class:`WorldMonitor`, plus ``"world"`` for geoms on the world body
    (a floor). Contacts between geoms of one object, or with geoms of no object, are skipped.
    ``num`` counts the pair's active contacts (``efc_address >= 0``); ``force`` and ``torque``
    are the forces ``mj_contactForce`` reports, rotated to the world frame and summed, acting on
    ``o1`` (the name that sorts first) from ``o2``; ``torque`` is taken about ``o1``'s root body
    origin and includes the torsional/rolling torques of condim 4/6 contacts; ``normal`` is the
    normal-force-weighted mean contact normal pointing from ``o1`` to ``o2``, normalised.

    A pair gets a row when it starts touching, whenever ``num`` changes or a value moves more than
    its tolerance from the last row, and a closing row with ``num == 0`` (zero vectors) at the
    first sample it no longer touches.

    Parameters
    ----------
    model : mujoco.MjModel
    objects : dict name -> list of body names, optional
    tolerances : dict, optional
        Overrides for ``force`` (N), ``torque`` (N m), ``normal``.
    ignore : sequence of (pattern, pattern), optional
        Glob patterns of object pairs not to log, e.g. ``[("mix_*", "mix_*")]``.
    chunk : int
        Samples buffered before a flush.
    """

    def __init__(self, model: mujoco.MjModel, *, objects: Mapping[str, Sequence[str]] | None
                 = None, tolerances: Mapping[str, float] | None = None,
                 ignore: Sequence[tuple[str, str]] = (), chunk: int = 250):
        if chunk < 1:
            raise ValueError(f"chunk must be >= 1 sample, got {chunk!r}")
        self.objects = sorted_by_name(resolve_objects(model, objects, include_world=True))
        self.tolerances = resolve_tolerances(tolerances, _KEYS)
        names = self.objects.names
        n = len(names)
        self._pyramidal = model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
        skip = np.zeros((n, n), bool)
        for pa_, pb in ignore:
            ma = np.array([fnmatch.fnmatchcase(x, pa_) for x in names], bool)
            mb = np.array([fnmatch.fnmatchcase(x, pb) for x in names], bool)
            skip |= np.outer(ma, mb) | np.outer(mb, ma)
        self._skip = skip.ravel() if skip.any() else None
        self._geom_object = self.objects.geom_object
        roots = self.objects.roots
        self._lo = int(roots.min()) if n else 0
        self._roots = roots - self._lo
        nb = int(roots.max()) + 1 - self._lo if n else 0
        self._cap = chunk
        self._n = 0
        self._t = np.empty(chunk)
        self._xroot = np.empty((chunk, nb, 3))
        self._count = np.zeros(chunk, np.int64)
        self._efc_off = np.zeros(chunk, np.int64)
        self._fill = 0
        self._efc_fill = 0
        self._alloc(max(64, 16 * chunk), max(256, 48 * chunk))
        self._tol = np.r_[0.5, np.full(3, self.tolerances["force"]),
                          np.full(3, self.tolerances["torque"]),
                          np.full(3, self.tolerances["normal"])]
        self._grid = CellGrid(self._tol)
        # Pair slots: a pair's held row lives at its slot; the table maps pair keys to slots.
        self._slot_of = np.full(n * n, -1, np.int64)
        self._open = np.zeros(0, bool)  # touching at the last sample
        self._last_q = np.zeros((0, 10))  # cells and values at the last sample, per slot
        self._last_v = np.zeros((0, 10))
        self._end_rows = np.zeros(0, np.int64)  # slots with a row at the last sample
        self._slot_pair = np.zeros((0, 2), np.int64)
        self._rows: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._last_t = None
        self.samples = 0

    @property
    def names(self) -> tuple[str, ...]:
        return self.objects.names

    def _alloc(self, ncon: int, nefc: int) -> None:
        def grow(name, shape, dtype):
            old = getattr(self, name, None)
            new = np.zeros(shape, dtype)
            if old is not None:
                if len(shape) == 2 and name in ("_frame", "_pos"):
                    new[:, : old.shape[1]] = old
                else:
                    new[: len(old)] = old
            setattr(self, name, new)

        grow("_geom", (ncon, 2), np.int32)
        grow("_adr", (ncon,), np.int64)
        grow("_dim", (ncon,), np.int32)
        grow("_frame", (9, ncon), np.float64)  # component-major: long rows for numpy
        grow("_pos", (3, ncon), np.float64)
        grow("_fric", (ncon, 5), np.float64)
        grow("_efc", (nefc,), np.float64)

    def sample(self, data: mujoco.MjData) -> None:
        """Record the current contacts (call after every ``mj_step``; array copies only)."""
        i = self._n
        if i == self._cap:
            self.flush()
            i = 0
        self._t[i] = data.time
        self._xroot[i] = data.xpos[self._lo : self._lo + self._xroot.shape[1]]
        nc = data.ncon
        self._count[i] = nc
        self._n = i + 1
        if nc == 0:
            return
        s = self._fill
        e = s + nc
        # Contacts come last among the constraints, so their rows are one slice of efc_force.
        base = data.ne + data.nf + data.nl
        ne = data.nefc - base
        eo = self._efc_fill
        if e > self._adr.size or eo + ne > self._efc.size:
            self._alloc(max(2 * e, self._adr.size), max(2 * (eo + ne), self._efc.size))
        c = data.contact
        self._geom[s:e] = c.geom
        self._adr[s:e] = c.efc_address
        self._dim[s:e] = c.dim
        self._frame[:, s:e] = c.frame.T
        self._pos[:, s:e] = c.pos.T
        if self._pyramidal:
            self._fric[s:e] = c.friction
        self._efc[eo : eo + ne] = data.efc_force[base:]
        self._efc_off[i] = eo - base
        self._fill = e
        self._efc_fill = eo + ne

    def _slots(self, o1: np.ndarray, o2: np.ndarray) -> np.ndarray:
        n = len(self.names)
        key = o1 * n + o2
        slot = self._slot_of[key]
        new = slot < 0
        if new.any():
            fresh = np.unique(key[new])
            first = self._open.size
            self._slot_of[fresh] = np.arange(first, first + fresh.size)
            self._open = np.r_[self._open, np.zeros(fresh.size, bool)]
            self._last_q = np.vstack([self._last_q, np.zeros((fresh.size, 10))])
            self._last_v = np.vstack([self._last_v, np.zeros((fresh.size, 10))])
            self._slot_pair = np.vstack([self._slot_pair,
                                         np.stack([fresh // n, fresh % n], axis=1)])
            slot = self._slot_of[key]
        return slot

    def pair_states(self, k: int | None = None):
        """Per-sample, per-pair sums of the buffered contacts.

        Returns
        -------
        step : ndarray of int, shape (m,)
            Index of the sample in the chunk.
        slot : ndarray of int, shape (m,)
            Pair slot (``o1, o2`` in ``_slot_pair``).
        values : ndarray, shape (10, m)
            ``num``, force (3), torque (3), normal (3), component-major; entries sorted by
            (slot, step).
        """
        k = self._n if k is None else k
        nc = self._fill
        n = len(self.names)
        step = np.repeat(np.arange(k), self._count[:k])
        oo = self._geom_object[self._geom[:nc]]
        oa, ob = oo[:, 0].astype(np.int64), oo[:, 1].astype(np.int64)
        key = oa * n + ob
        use = (self._adr[:nc] >= 0) & (oa >= 0) & (ob >= 0) & (oa != ob)
        if self._skip is not None:
            use &= ~self._skip[np.where(use, key, 0)]
        adr, dim = self._adr[:nc], self._dim[:nc]
        fr, pos, fric = self._frame[:, :nc], self._pos[:, :nc], self._fric[:nc]
        if not use.all():
            idx = np.flatnonzero(use)
            step, oa, ob = step[idx], oa[idx], ob[idx]
            adr, dim, fric = adr[idx], dim[idx], fric[idx]
            fr, pos = fr[:, idx], pos[:, idx]
        m = step.size
        f6 = contact_frame_forces(self._efc, adr + self._efc_off[step], dim, fric,
                                  self._pyramidal)
        # The contact frame's rows are its axes; its normal points from geom 1 to geom 2, and
        # the force is the one geom 1 exerts on geom 2. Ids are in name order: o1 = min.
        swap = oa > ob
        o1 = np.where(swap, ob, oa)
        o2 = np.where(swap, oa, ob)
        sign = np.where(swap, 1.0, -1.0)
        sf = f6[:3] * sign
        V = np.empty((10, m))
        V[0] = 1.0
        tangential = bool(np.any(dim > 1))
        for i in range(3):
            np.multiply(fr[i], sf[0], out=V[1 + i])
            if tangential:
                V[1 + i] += fr[3 + i] * sf[1]
                V[1 + i] += fr[6 + i] * sf[2]
            np.multiply(fr[i], -sf[0], out=V[7 + i])
        nb = self._xroot.shape[1]
        rows = step * nb + self._roots[o1]
        root = self._xroot[:k].reshape(-1, 3)
        a = [pos[i] - root[rows, i] for i in range(3)]
        F = V[1:4]
        np.subtract(a[1] * F[2], a[2] * F[1], out=V[4])
        np.subtract(a[2] * F[0], a[0] * F[2], out=V[5])
        np.subtract(a[0] * F[1], a[1] * F[0], out=V[6])
        if np.any(dim > 3):
            st = f6[3:] * sign
            for i in range(3):
                V[4 + i] += fr[i] * st[0] + fr[3 + i] * st[1] + fr[6 + i] * st[2]
        slot = self._slots(o1, o2)
        if self._open.size < 2**15:
            # Input is in step order; a stable 16-bit radix sort by slot gives (slot, step).
            order = np.argsort(slot.astype(np.int16), kind="stable")
        else:
            order = np.argsort(slot * k + step, kind="stable")
        step, slot = step[order], slot[order]
        if m == 0:
            return step, slot, np.zeros((0, 10))
        new = np.r_[True, (step[1:] != step[:-1]) | (slot[1:] != slot[:-1])]
        first = np.flatnonzero(new)
        if first.size == m:
            vals = np.take(V, order, axis=1)
        else:
            # Sum contacts of one pair and sample without reordering V: group ids in place.
            gid = np.empty(m, np.int64)
            gid[order] = np.cumsum(new) - 1
            vals = np.stack([np.bincount(gid, weights=V[i], minlength=first.size)
                             for i in range(10)])
        nsum = vals[7:10]
        norm = np.sqrt((nsum * nsum).sum(axis=0))
        np.divide(nsum, norm, out=nsum, where=norm > 0)
        return step[first], slot[first], vals

    def flush(self) -> None:
        """Turn the buffered chunk into rows: starts, changes and closing rows per pair."""
        k = self._n
        if k == 0:
            return
        t = self._t[:k].copy()
        step, slot, vals = self.pair_states(k)
        Q = self._grid.cells(vals.T).T  # (10, m) view of the cells
        m = step.size
        same = np.zeros(m, bool)  # the entry before is this pair at the sample before
        if m > 1:
            same[1:] = (slot[1:] == slot[:-1]) & (step[1:] == step[:-1] + 1)
        cont = (step == 0) & self._open[slot]  # continues from the previous chunk
        changed = np.zeros(m, bool)
        if m > 1:
            changed[1:] = (Q[:, 1:] != Q[:, :-1]).any(axis=0)
        if cont.any():
            changed[cont] = (Q[:, cont].T != self._last_q[slot[cont]]).any(axis=1)
        emit = np.flatnonzero(~(same | cont) | changed)
        end = np.r_[~same[1:], True] if m else np.zeros(0, bool)
        closing = np.flatnonzero(end & (step < k - 1))
        # Pairs open at the previous chunk's end with no entry at its first sample end there.
        was_open = np.flatnonzero(self._open)
        gone = np.setdiff1d(was_open, slot[cont], assume_unique=True)
        self._open[:] = False
        still = np.flatnonzero(end & (step == k - 1))
        self._open[slot[still]] = True
        self._last_q[slot[still]] = Q[:, still].T
        self._last_v[slot[still]] = vals[:, still].T
        r_step = np.concatenate([step[emit], step[closing] + 1, np.zeros(gone.size, np.int64)])
        r_slot = np.concatenate([slot[emit], slot[closing], gone])
        r_vals = np.concatenate([vals[:, emit].T, np.zeros((closing.size + gone.size, 10))])
        order = np.lexsort((r_slot, r_step))
        r_step, r_slot, r_vals = r_step[order], r_slot[order], r_vals[order]
        if r_step.size:
            self._rows.append((t[r_step], r_slot, r_vals))
        self._end_rows = r_slot[r_step == k - 1]
        self._last_t = t[-1]
        self.samples += k
        self._n = 0
        self._fill = 0
        self._efc_fill = 0

    def table(self) -> pa.Table:
        """All rows so far as a ``CONTACT_SCHEMA`` table sorted by time. Pairs still touching
        at the last sample get a row there (the state that holds until the end)."""
        self.flush()
        rows = list(self._rows)
        # Pairs still touching get the last sample's values, unless they have a row there.
        todo = np.setdiff1d(np.flatnonzero(self._open), self._end_rows)
        if todo.size:
            rows.append((np.full(todo.size, self._last_t), todo, self._last_v[todo]))
        if not rows:
            return CONTACT_SCHEMA.empty_table()
        t = np.concatenate([r[0] for r in rows])
        slot = np.concatenate([r[1] for r in rows])
        v = np.concatenate([r[2] for r in rows])
        pair = self._slot_pair[slot]
        cols = [pa.array(t), names_array(pair[:, 0], self.names),
                names_array(pair[:, 1], self.names), pa.array(v[:, 0].astype(np.int32))]
        cols += [pa.array(v[:, j].astype(np.float32)) for j in range(1, 10)]
        return pa.Table.from_arrays(cols, schema=CONTACT_SCHEMA)
