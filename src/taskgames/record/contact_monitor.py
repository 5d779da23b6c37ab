"""The contact monitor: ⟨time, o1, o2, num, force, torque, normal⟩ per object pair, on change."""

from __future__ import annotations

import fnmatch
from collections.abc import Mapping, Sequence

import mujoco
import numpy as np
import pyarrow as pa

from taskgames.record.kernels import pair_rows, pair_sums
from taskgames.record.objects import resolve_objects, sorted_by_name
from taskgames.record.onchange import quanta, quantise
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
    normal-force-weighted mean contact normal pointing from ``o1`` to ``o2``, normalised (zero
    when the normal force is zero).

    A pair gets a row when it starts touching, whenever ``num`` changes or a value moves more
    than its tolerance from the pair's last row, and a closing row with ``num == 0`` (zero
    vectors) at the first sample it no longer touches. :meth:`sample` sums the step's contacts
    per pair in one compiled call that reads MjData's contact array in place (no copies of
    MuJoCo's strided fields); the on-change selection runs compiled per chunk in :meth:`flush`.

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
    max_contacts : int
        Also flush once this many per-pair sums are buffered (buffers that stay in the CPU
        cache are cheaper to fill).
    """

    def __init__(self, model: mujoco.MjModel, *, objects: Mapping[str, Sequence[str]] | None
                 = None, tolerances: Mapping[str, float] | None = None,
                 ignore: Sequence[tuple[str, str]] = (), chunk: int = 250,
                 max_contacts: int = 8192):
        if chunk < 1:
            raise ValueError(f"chunk must be >= 1 sample, got {chunk!r}")
        self.objects = sorted_by_name(resolve_objects(model, objects, include_world=True))
        self.tolerances = resolve_tolerances(tolerances, _KEYS)
        names = self.objects.names
        n = len(names)
        self._n_obj = n
        self._pyramidal = model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
        max_dim = max(int(model.geom_condim.max()) if model.ngeom else 1,
                      int(model.pair_dim.max()) if model.npair else 1)
        # Friction coefficients only enter the decoding of a pyramidal cone with condim > 1.
        self._n_fric = max_dim - 1 if self._pyramidal else 0
        skip = np.zeros((n, n), bool)
        for pat_a, pat_b in ignore:
            ma = np.array([fnmatch.fnmatchcase(x, pat_a) for x in names], bool)
            mb = np.array([fnmatch.fnmatchcase(x, pat_b) for x in names], bool)
            skip |= np.outer(ma, mb) | np.outer(mb, ma)
        self._skip = skip.ravel() if skip.any() else np.zeros(0, bool)
        self._geom_object = self.objects.geom_object.astype(np.int64)
        self._roots = self.objects.roots.astype(np.int64)
        self._cap = chunk
        self._n = 0
        self._t = np.empty(chunk)
        self._ng = 0
        self._max_contacts = max_contacts
        self._grow_groups(1024)
        self._data: mujoco.MjData | None = None
        tol = np.r_[0.0, np.full(3, self.tolerances["force"]),
                    np.full(3, self.tolerances["torque"]), np.full(3, self.tolerances["normal"])]
        self._quanta = quanta(tol)
        self._tol = tol - self._quanta / 2  # num (column 0) is compared exactly
        # Per-pair state lives at the pair's slot; slot_of maps o1 * n + o2 to it.
        self._slot_of = np.full(n * n, -1, np.int64)
        self._n_slots = 0
        self._grow_slots(256)
        self._n_open = 0
        self._rows: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._end_rows = np.zeros(0, np.int64)
        self._last_t = None
        self.samples = 0

    def __getstate__(self) -> dict:
        # The views into an MjData's memory would unpickle as copies that no longer follow
        # it: they are left out and made again at the next sample.
        state = dict(self.__dict__)
        for name in ('_data', '_cf', '_ci'):
            state.pop(name, None)
        state["_data"] = None
        return state

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the monitored objects, in the order of their ids in the contact rows."""
        return self.objects.names

    def _grow_groups(self, size: int) -> None:
        """Room for ``size`` buffered per-pair sums (keeps those already buffered)."""
        old = getattr(self, "_g_step", None)
        if old is not None and size <= old.size:
            return
        size = max(size, 2 * (0 if old is None else old.size))
        step, slot, vals = np.empty(size, np.int64), np.empty(size, np.int64), np.empty((size, 10))
        if old is not None:
            k = self._ng
            step[:k], slot[:k], vals[:k] = old[:k], self._g_slot[:k], self._g_vals[:k]
        self._g_step, self._g_slot, self._g_vals = step, slot, vals

    def _bind(self, data: mujoco.MjData) -> None:
        """Views of ``data``'s contact array as rows of float64 and int32 (no copies).

        MuJoCo keeps the contacts at the start of MjData's arena (``d->contact = d->arena``,
        fixed for the life of the MjData); the views cover the arena, whose size is fixed too,
        and hold ``data`` so that its memory outlives them. Field offsets are read from the
        bindings' own arrays, so they follow MuJoCo's layout.
        """
        c = data.contact  # with at least one contact: empty arrays carry no address
        base = _address(c.dist)
        size = int(c.dist.strides[0])
        offsets = {k: _address(getattr(c, k)) - base
                   for k in ("pos", "frame", "friction", "dim", "geom", "efc_address")}
        rows = int(data.narena) // size
        raw = np.asarray(_Memory(base, rows * size)).reshape(rows, size)
        self._cf = raw.view(np.float64)
        self._ci = raw.view(np.int32)
        self._off = np.array([offsets["pos"] // 8, offsets["frame"] // 8,
                              offsets["friction"] // 8, offsets["dim"] // 4,
                              offsets["geom"] // 4, offsets["efc_address"] // 4], np.int64)
        self._contact_base = base
        self._data = data

    def _grow_slots(self, size: int) -> None:
        old = getattr(self, "_held", None)
        S = 0 if old is None else old.shape[0]
        if size <= S:
            return
        size = max(size, 2 * S)

        def grow(arr, shape, fill, dtype):
            new = np.full(shape, fill, dtype)
            if arr is not None:
                new[: len(arr)] = arr
            return new

        self._held = grow(old, (size, 10), 0.0, np.float64)
        self._last_vals = grow(getattr(self, "_last_vals", None), (size, 10), 0.0, np.float64)
        self._last_seen = grow(getattr(self, "_last_seen", None), size, -2, np.int64)
        self._mark = grow(getattr(self, "_mark", None), size, -1, np.int64)
        self._open_slots = grow(getattr(self, "_open_slots", None), size, 0, np.int64)

    def sample(self, data: mujoco.MjData) -> None:
        """Record the current contacts (call after every ``mj_step``; one compiled call)."""
        i = self._n
        if i == self._cap or self._ng > self._max_contacts:
            self.flush()
            i = 0
        self._t[i] = data.time
        self._n = i + 1
        nc = data.ncon
        if nc == 0:
            return
        if data is not self._data:
            self._bind(data)
        if self._ng + nc > self._g_step.size:
            self._grow_groups(self._ng + nc)
        if self._n_slots + nc >= self._held.shape[0]:
            self._grow_slots(self._n_slots + nc + 1)
        self._ng, self._n_slots = pair_sums(
            i, nc, self._cf, self._ci, self._off, data.efc_force, data.xpos, self._roots,
            self._geom_object, self._skip, self._pyramidal, self._n_obj, self._slot_of,
            self._n_slots, self._g_step, self._g_slot, self._g_vals, self._mark, self._ng)

    def pair_states(self, k: int | None = None):
        """Per-sample, per-pair sums of the buffered samples (does not consume them).

        Returns
        -------
        step : ndarray of int, shape (m,)
            Index of the sample in the chunk (non-decreasing).
        slot : ndarray of int, shape (m,)
            Pair slot; :meth:`pairs` gives its (o1, o2) ids.
        values : ndarray, shape (m, 10)
            ``num``, force (3), torque (3), normal (3).
        """
        ng = self._ng
        if k is not None and k < self._n:
            ng = int(np.searchsorted(self._g_step[:ng], k))
        return self._g_step[:ng], self._g_slot[:ng], self._g_vals[:ng]

    def pairs(self) -> np.ndarray:
        """(o1, o2) object ids of every slot, shape (n_slots, 2)."""
        keys = np.flatnonzero(self._slot_of >= 0)
        out = np.zeros((self._n_slots, 2), np.int64)
        out[self._slot_of[keys]] = np.stack([keys // self._n_obj, keys % self._n_obj], axis=1)
        return out

    def flush(self) -> None:
        """Turn the buffered chunk into rows: starts, changes and closing rows per pair."""
        k = self._n
        if k == 0:
            return
        t = self._t[:k].copy()
        if self._data is not None and self._data.ncon:
            # The arena's contacts must not have moved (see _bind): checked once per chunk.
            if _address(self._data.contact.dist) != self._contact_base:
                raise RuntimeError("MuJoCo moved MjData's contact array; this MuJoCo version "
                                   "breaks the contact monitor's assumption (contacts at the "
                                   "start of the arena): pin the MuJoCo version of pyproject")
        step, slot, vals = self.pair_states(k)
        cap = 2 * step.size + self._n_open + 1
        r_step = np.empty(cap, np.int64)
        r_slot = np.empty(cap, np.int64)
        r_vals = np.empty((cap, 10))
        nr, self._n_open = pair_rows(k, step, slot, vals, step.size, self._tol, self._held,
                                     self._last_seen, self._last_vals, self._open_slots,
                                     self._n_open, self.samples, r_step, r_slot, r_vals)
        if nr:
            # Quantised and component-major per chunk, while the rows are in the CPU cache.
            self._rows.append((t[r_step[:nr]], r_slot[:nr].astype(np.int32),
                               np.ascontiguousarray(quantise(r_vals[:nr], self._quanta).T)))
        self._end_rows = r_slot[:nr][r_step[:nr] == k - 1]
        self._last_t = t[-1]
        self.samples += k
        self._n = 0
        self._ng = 0

    def table(self) -> pa.Table:
        """All rows so far as a ``CONTACT_SCHEMA`` table sorted by time. Pairs still touching
        at the last sample get a row there (the state that holds until the end).
        """
        self.flush()
        rows = list(self._rows)
        # Pairs still touching get the last sample's values, unless they have a row there.
        todo = np.setdiff1d(self._open_slots[: self._n_open], self._end_rows)
        if todo.size:
            rows.append((np.full(todo.size, self._last_t), todo.astype(np.int32),
                         np.ascontiguousarray(quantise(self._last_vals[todo], self._quanta).T)))
        if not rows:
            return CONTACT_SCHEMA.empty_table()
        t = np.concatenate([r[0] for r in rows])
        slot = np.concatenate([r[1] for r in rows])
        v = np.concatenate([r[2] for r in rows], axis=1)  # (10, rows) float32
        pairs = self.pairs().astype(np.int32)
        cols = [pa.array(t), names_array(pairs[:, 0][slot], self.names),
                names_array(pairs[:, 1][slot], self.names), pa.array(v[0].astype(np.int32))]
        cols += [pa.array(col) for col in v[1:]]
        return pa.Table.from_arrays(cols, schema=CONTACT_SCHEMA)


def _address(a: np.ndarray) -> int:
    """Address of the first element of an array view."""
    return int(a.__array_interface__["data"][0])


class _Memory:
    """Bytes of memory owned by someone else, as numpy's array interface describes them."""

    def __init__(self, address: int, nbytes: int):
        self.__array_interface__ = {"data": (address, False), "shape": (nbytes,),
                                    "typestr": "|u1", "version": 3}


_WARM_UP_XML = """<mujoco><worldbody><geom name="floor" type="plane" size="1 1 .1"/>
<body name="a" pos="0 0 .02"><freejoint/><geom type="sphere" size=".02"/></body>
<body name="b" pos=".03 0 .02"><freejoint/><geom type="box" size=".02 .02 .02"/></body>
</worldbody></mujoco>"""


def warm_up() -> float:
    """Load the monitors' and the kitchen's compiled kernels now (numba reads its cache:
    ~0.2-0.4 s of CPU once per process), so that the first trial of a process does not pay it
    mid-game.

    Runs both monitors on a tiny scene and the hand's PIDs and the particle count on dummy
    arrays, which calls the kernels with the same argument types as a real recording. Returns
    the CPU seconds it took.
    """
    import time

    from taskgames.record.world_monitor import WorldMonitor

    t0 = time.thread_time()
    model = mujoco.MjModel.from_xml_string(_WARM_UP_XML)
    data = mujoco.MjData(model)
    world, contacts = WorldMonitor(model), ContactMonitor(model)
    for _ in range(20):
        mujoco.mj_step(model, data)
        world.sample(data)
        contacts.sample(data)
    world.table()
    contacts.table()
    # The kitchen's own compiled steps: the hand's PIDs and the particle count.
    from taskgames.sim.containers import CONTAINERS
    from taskgames.sim.hand_pid import BUFFER_SIZE, hand_control
    from taskgames.sim.kitchen import Maker, count_particles

    z3, q = np.zeros(3), np.array([1.0, 0, 0, 0])
    buf = np.zeros(BUFFER_SIZE)
    buf[3] = 1.0  # a unit target quaternion
    hand_control(np.r_[z3, q], np.zeros(6), np.zeros(2), buf, np.array([0, 0, 0, 1], np.int64),
                 0.001)
    count_particles(np.zeros((1, 3)), z3, q, CONTAINERS["mug"], Maker())
    return time.thread_time() - t0
