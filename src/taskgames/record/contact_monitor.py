"""The contact monitor: ⟨time, o1, o2, num, force, torque, normal⟩ per object pair, on change."""

from __future__ import annotations

import fnmatch
from collections.abc import Mapping, Sequence

import mujoco
import numpy as np
import pyarrow as pa

from taskgames.record.contact_forces import contact_frame_forces
from taskgames.record.objects import resolve_objects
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
        self.objects = resolve_objects(model, objects, include_world=True)
        self.tolerances = resolve_tolerances(tolerances, _KEYS)
        names = self.objects.names
        n = len(names)
        self._pyramidal = model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
        self._rank = np.argsort(np.argsort(np.array(names, dtype=object))).astype(np.int64)
        self._skip = np.eye(n, dtype=bool)
        for pa_, pb in ignore:
            ma = np.array([fnmatch.fnmatchcase(x, pa_) for x in names], bool)
            mb = np.array([fnmatch.fnmatchcase(x, pb) for x in names], bool)
            self._skip |= np.outer(ma, mb) | np.outer(mb, ma)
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
        # Pair slots: a pair's held row lives at its slot; the table maps pair keys to slots.
        self._slot_of = np.full(n * n, -1, np.int64)
        self._held = np.zeros((0, 10))
        self._seen = np.zeros(0, np.int64)  # global index of the last sample a slot touched
        self._open = np.zeros(0, np.int64)  # slots touching at the last sample
        self._open_vals = np.zeros((0, 10))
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
                new[: len(old)] = old
            setattr(self, name, new)

        grow("_geom", (ncon, 2), np.int32)
        grow("_adr", (ncon,), np.int64)
        grow("_dim", (ncon,), np.int32)
        grow("_frame", (ncon, 9), np.float64)
        grow("_pos", (ncon, 3), np.float64)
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
        if e > len(self._adr) or eo + ne > len(self._efc):
            self._alloc(max(2 * e, len(self._adr)), max(2 * (eo + ne), len(self._efc)))
        c = data.contact
        self._geom[s:e] = c.geom
        self._adr[s:e] = c.efc_address
        self._dim[s:e] = c.dim
        self._frame[s:e] = c.frame
        self._pos[s:e] = c.pos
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
            first = self._held.shape[0]
            self._slot_of[fresh] = np.arange(first, first + fresh.size)
            self._held = np.vstack([self._held, np.zeros((fresh.size, 10))])
            self._seen = np.r_[self._seen, np.full(fresh.size, -2, np.int64)]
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
        values : ndarray, shape (m, 10)
            ``num``, force (3), torque (3), normal (3); rows sorted by (step, slot).
        """
        k = self._n if k is None else k
        nc = self._fill
        step = np.repeat(np.arange(k), self._count[:k])
        geom = self._geom[:nc]
        oa = self._geom_object[geom[:, 0]].astype(np.int64)
        ob = self._geom_object[geom[:, 1]].astype(np.int64)
        use = (self._adr[:nc] >= 0) & (oa >= 0) & (ob >= 0)
        use[use] = ~self._skip[oa[use], ob[use]]
        idx = np.flatnonzero(use)
        step, oa, ob = step[idx], oa[idx], ob[idx]
        adr = self._adr[idx] + self._efc_off[step]
        f6 = contact_frame_forces(self._efc, adr, self._dim[idx], self._fric[idx],
                                  self._pyramidal)
        frame = self._frame[idx].reshape(-1, 3, 3)
        # The contact frame's rows are its axes; its normal points from geom 1 to geom 2, and
        # the force is the one geom 1 exerts on geom 2.
        force = np.einsum("mi,mij->mj", f6[:, :3], frame)
        swap = self._rank[oa] > self._rank[ob]
        o1 = np.where(swap, ob, oa)
        o2 = np.where(swap, oa, ob)
        sign = np.where(swap, 1.0, -1.0)[:, None]
        f_o1 = sign * force
        t_o1 = np.cross(self._pos[idx] - self._xroot[step, self._roots[o1]], f_o1)
        if np.any(self._dim[idx] > 3):
            t_o1 += sign * np.einsum("mi,mij->mj", f6[:, 3:], frame)
        wn = -sign * frame[:, 0] * f6[:, :1]
        slot = self._slots(o1, o2)
        S = self._held.shape[0]
        if S < 2**15 and k < 2**15:
            # Two stable radix sorts of 16-bit keys: by slot, then by step.
            order = np.argsort(slot.astype(np.int16), kind="stable")
            order = order[np.argsort(step[order].astype(np.int16), kind="stable")]
        else:
            order = np.argsort(step * S + slot)
        step, slot = step[order], slot[order]
        first = np.r_[True, (step[1:] != step[:-1]) | (slot[1:] != slot[:-1])]
        starts = np.flatnonzero(first)
        vals = np.empty((starts.size, 10))
        if starts.size:
            vals[:, 0] = np.diff(np.r_[starts, step.size])
            vals[:, 1:4] = np.add.reduceat(f_o1[order], starts, axis=0)
            vals[:, 4:7] = np.add.reduceat(t_o1[order], starts, axis=0)
            nsum = np.add.reduceat(wn[order], starts, axis=0)
            norm = np.linalg.norm(nsum, axis=1, keepdims=True)
            vals[:, 7:10] = np.divide(nsum, norm, out=np.zeros_like(nsum), where=norm > 0)
        return step[starts], slot[starts], vals

    def flush(self) -> None:
        """Turn the buffered chunk into rows: starts, changes and closing rows per pair."""
        k = self._n
        if k == 0:
            return
        t = self._t[:k].copy()
        step, slot, vals = self.pair_states(k)
        out_step, out_slot, out_vals = [], [], []
        bounds = np.searchsorted(step, np.arange(k + 1))
        held, tol, seen = self._held, self._tol, self._seen
        prev = self._open
        g0 = self.samples
        for i in range(k):
            s = slot[bounds[i] : bounds[i + 1]]
            v = vals[bounds[i] : bounds[i + 1]]
            g = g0 + i
            emit = np.flatnonzero((seen[s] != g - 1) | (np.abs(v - held[s]) > tol).any(axis=1))
            seen[s] = g
            if prev.size:
                # Pairs that touched at the previous sample but not now get a closing row now.
                gone = prev[seen[prev] != g]
                if gone.size:
                    out_step.append(np.full(gone.size, i))
                    out_slot.append(gone)
                    out_vals.append(np.zeros((gone.size, 10)))
                    held[gone] = 0.0
            if emit.size:
                held[s[emit]] = v[emit]
                out_step.append(np.full(emit.size, i))
                out_slot.append(s[emit])
                out_vals.append(v[emit])
            prev = s
        self._open = prev
        self._open_vals = v
        if out_step:
            st = np.concatenate(out_step)
            self._rows.append((t[st], np.concatenate(out_slot), np.concatenate(out_vals)))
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
        if self._open.size:
            # The last sample's own values, unless a row was written at that sample already.
            last = rows[-1] if rows else (np.zeros(0), np.zeros(0, np.int64), None)
            done = last[1][last[0] == self._last_t]
            todo = ~np.isin(self._open, done)
            if todo.any():
                rows.append((np.full(int(todo.sum()), self._last_t), self._open[todo],
                             self._open_vals[todo]))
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
