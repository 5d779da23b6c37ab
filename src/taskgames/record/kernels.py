"""Compiled loops of the monitors (numba): the dead band and the per-pair contact sums.

Both are sequential by nature (a dead band compares with the last *written* value), so they are
plain loops compiled once (``cache=True`` keeps the machine code between runs).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def dead_band(X, tol, held, started, keep):  # pragma: no cover - compiled
    """Mark in ``keep`` (T, n) the samples of ``X`` (T, n, k) that move a component by more
    than ``tol`` (k,) from the held value; ``held`` (n, k) and ``started`` (n,) carry over.
    """
    T, n, k = X.shape
    for j in range(n):
        for t in range(T):
            emit = not started[j]
            if not emit:
                for c in range(k):
                    if abs(X[t, j, c] - held[j, c]) > tol[c]:
                        emit = True
                        break
            if emit:
                started[j] = True
                keep[t, j] = True
                for c in range(k):
                    held[j, c] = X[t, j, c]


@numba.njit(cache=True, nogil=True)
def pair_sums(s, ncon, cf, ci, off, efc, xpos, roots, geom_object, skip, pyramidal, n_obj,
              slot_of, next_slot, g_step, g_slot, g_vals, mark, ng):  # pragma: no cover
    """Add one sample's contacts, summed per object pair as ``mj_contactForce`` reports them.

    ``cf`` (rows, k) float64 and ``ci`` (rows, 2k) int32 are views of MjData's contact array
    (one row per ``mjContact``); ``off`` holds the fields' offsets in those units (pos, frame,
    friction as float64 columns; dim, geom, efc_address as int32 columns). Groups are appended
    from ``ng`` on into ``g_step`` (= ``s``), ``g_slot``, ``g_vals`` (num, force on o1, torque
    on o1 about its root, normal o1 -> o2, normalised); new pairs get the next free slot in
    ``slot_of``. Returns (number of groups, next free slot).
    """
    o_pos, o_frame, o_fric, o_dim, o_geom, o_adr = off[0], off[1], off[2], off[3], off[4], off[5]
    ng0 = ng
    f = np.zeros(6)
    for i in range(ncon):
        a_obj = geom_object[ci[i, o_geom]]
        b_obj = geom_object[ci[i, o_geom + 1]]
        adr = ci[i, o_adr]
        if adr < 0 or a_obj < 0 or b_obj < 0 or a_obj == b_obj:
            continue
        if skip.size and skip[a_obj * n_obj + b_obj]:
            continue
        # mj_contactForce: decode the pyramid, or copy the elliptic cone's rows.
        d = ci[i, o_dim]
        for q in range(6):
            f[q] = 0.0
        if d == 1:
            f[0] = efc[adr]
        elif pyramidal:
            for q in range(2 * (d - 1)):
                f[0] += efc[adr + q]
            for q in range(d - 1):
                f[q + 1] = (efc[adr + 2 * q] - efc[adr + 2 * q + 1]) * cf[i, o_fric + q]
        else:
            for q in range(d):
                f[q] = efc[adr + q]
        # Ids are in name order, o1 = the smaller; the force is geom 1's on geom 2.
        if a_obj < b_obj:
            o1, o2, sign = a_obj, b_obj, -1.0
        else:
            o1, o2, sign = b_obj, a_obj, 1.0
        key = o1 * n_obj + o2
        p = slot_of[key]
        if p < 0:
            p = next_slot
            slot_of[key] = p
            next_slot += 1
        m = mark[p]
        if not (ng0 <= m < ng and g_slot[m] == p):
            mark[p] = ng
            g_step[ng] = s
            g_slot[ng] = p
            for q in range(10):
                g_vals[ng, q] = 0.0
            ng += 1
        g = mark[p]
        g_vals[g, 0] += 1.0
        r = roots[o1]
        ax = cf[i, o_pos] - xpos[r, 0]
        ay = cf[i, o_pos + 1] - xpos[r, 1]
        az = cf[i, o_pos + 2] - xpos[r, 2]
        fr = o_frame
        fx = sign * (cf[i, fr] * f[0] + cf[i, fr + 3] * f[1] + cf[i, fr + 6] * f[2])
        fy = sign * (cf[i, fr + 1] * f[0] + cf[i, fr + 4] * f[1] + cf[i, fr + 7] * f[2])
        fz = sign * (cf[i, fr + 2] * f[0] + cf[i, fr + 5] * f[1] + cf[i, fr + 8] * f[2])
        g_vals[g, 1] += fx
        g_vals[g, 2] += fy
        g_vals[g, 3] += fz
        g_vals[g, 4] += ay * fz - az * fy
        g_vals[g, 5] += az * fx - ax * fz
        g_vals[g, 6] += ax * fy - ay * fx
        if d > 3:
            for q in range(3):
                g_vals[g, 4 + q] += sign * (cf[i, fr + q] * f[3] + cf[i, fr + 3 + q] * f[4]
                                            + cf[i, fr + 6 + q] * f[5])
        for q in range(3):
            g_vals[g, 7 + q] += -sign * cf[i, fr + q] * f[0]
    for g in range(ng0, ng):
        nx, ny, nz = g_vals[g, 7], g_vals[g, 8], g_vals[g, 9]
        norm = np.sqrt(nx * nx + ny * ny + nz * nz)
        if norm > 0:
            g_vals[g, 7] = nx / norm
            g_vals[g, 8] = ny / norm
            g_vals[g, 9] = nz / norm
    return ng, next_slot


@numba.njit(cache=True, nogil=True)
def pair_rows(n_steps, g_step, g_slot, g_vals, ng, tol, held, last_seen, last_vals,
              open_slots, n_open, sample0, r_step, r_slot, r_vals):  # pragma: no cover
    """Rows of the contact log: a pair's start, every move of a value by more than ``tol``
    from its held row, and a closing row (num 0) at the first sample it no longer touches.

    ``held``, ``last_seen`` (global sample index), ``last_vals`` are per slot; ``open_slots``
    [:n_open] are the slots touching at the previous sample and are replaced by those touching
    at the last sample of this chunk. Returns (number of rows, new n_open).
    """
    nr = 0
    g = 0
    prev = open_slots[:n_open].copy()
    for s in range(n_steps):
        gs = sample0 + s
        start_g = g
        while g < ng and g_step[g] == s:
            p = g_slot[g]
            emit = last_seen[p] != gs - 1
            if not emit:
                for q in range(10):
                    if abs(g_vals[g, q] - held[p, q]) > tol[q]:
                        emit = True
                        break
            last_seen[p] = gs
            for q in range(10):
                last_vals[p, q] = g_vals[g, q]
            if emit:
                for q in range(10):
                    held[p, q] = g_vals[g, q]
                    r_vals[nr, q] = g_vals[g, q]
                r_step[nr] = s
                r_slot[nr] = p
                nr += 1
            g += 1
        for p in prev:
            if last_seen[p] != gs:
                for q in range(10):
                    held[p, q] = 0.0
                    r_vals[nr, q] = 0.0
                r_step[nr] = s
                r_slot[nr] = p
                nr += 1
        prev = g_slot[start_g:g].copy()
    n_open = prev.size
    open_slots[:n_open] = prev
    return nr, n_open
