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


@numba.njit(cache=True, nogil=True)
def world_states(k, xpos, xquat, cvel, com, roots, arm_obj, arm_body, arm_tree,
                 X):  # pragma: no cover - compiled
    """Fill pos, quat, lin_vel and ang_vel (columns 0:13) of ``X`` (T, n, 19) float32 for the
    first ``k`` samples of the chunk's ``xpos``/``xquat`` (T, nb, 3/4), ``cvel`` (T, nb, 6) and
    ``subtree_com`` (T, nb, 3): the object ``j`` is body ``roots[j]``.

    ``cvel`` is the spatial velocity at the subtree centre of mass of the body's tree; the
    objects ``arm_obj`` (root ``arm_body``, tree ``arm_tree``) get the velocity of their root's
    origin, ``v - (x - com) x w``, with the operations of ``np.cross`` in its order.
    """
    n = roots.size
    for t in range(k):
        for j in range(n):
            b = roots[j]
            for q in range(3):
                X[t, j, q] = xpos[t, b, q]
            for q in range(4):
                X[t, j, 3 + q] = xquat[t, b, q]
            for q in range(3):
                X[t, j, 7 + q] = cvel[t, b, 3 + q]
                X[t, j, 10 + q] = cvel[t, b, q]
        for a in range(arm_obj.size):
            j = arm_obj[a]
            b, r = roots[j], arm_tree[a]
            ab = arm_body[a]
            a0 = xpos[t, ab, 0] - com[t, r, 0]
            a1 = xpos[t, ab, 1] - com[t, r, 1]
            a2 = xpos[t, ab, 2] - com[t, r, 2]
            w0, w1, w2 = cvel[t, b, 0], cvel[t, b, 1], cvel[t, b, 2]
            X[t, j, 7] = cvel[t, b, 3] - (a1 * w2 - a2 * w1)
            X[t, j, 8] = cvel[t, b, 4] - (a2 * w0 - a0 * w2)
            X[t, j, 9] = cvel[t, b, 5] - (a0 * w1 - a1 * w0)


@numba.njit(cache=True, nogil=True)
def sphere_boxes(k, xpos, roots, objs, radius, X):  # pragma: no cover - compiled
    """Boxes (columns 13:19 of ``X`` (T, n, 19)) of the objects ``objs`` made of one sphere
    centred on their root body ``roots[j]``: its position (``xpos`` (T, nb, 3)) plus or minus
    the radius (``radius`` 0: the point box of an object without geoms).
    """
    for t in range(k):
        for i in range(objs.size):
            j = objs[i]
            b = roots[j]
            r = radius[i]
            for q in range(3):
                c = xpos[t, b, q]
                X[t, j, 13 + q] = c - r
                X[t, j, 16 + q] = c + r


@numba.njit(cache=True, nogil=True)
def geom_boxes(k, xpos, xquat, body, gpos, grot, gc, gh, gtype, gsize, starts, obj,
               X):  # pragma: no cover - compiled
    """World AABBs of objects from their geoms, for the first ``k`` samples; boxes go to
    columns 13:19 of ``X`` (T, n, 19) of objects ``obj``, whose geoms are
    ``starts[i]:starts[i + 1]`` (the last to the end).

    Geom ``g`` sits at ``gpos``/``grot`` (3,)/(3, 3) in body ``body[g]``; ``gc``/``gh`` are the
    centre and half sizes of its local box, replaced by exact half extents for spheres (2),
    capsules (3), ellipsoids (4) and cylinders (5). The products are summed in index order, as
    ``np.matmul`` of ``record.bbox`` does.
    """
    ng = body.size
    Rb = np.empty((3, 3))
    R = np.empty((3, 3))
    lo = np.empty(3)
    hi = np.empty(3)
    c = np.empty(3)
    h = np.empty(3)
    for t in range(k):
        for i in range(obj.size):
            g_end = starts[i + 1] if i + 1 < obj.size else ng
            for q in range(3):
                lo[q] = np.inf
                hi[q] = -np.inf
            for g in range(starts[i], g_end):
                b = body[g]
                w, x, y, z = xquat[t, b, 0], xquat[t, b, 1], xquat[t, b, 2], xquat[t, b, 3]
                xx, yy, zz = x * x, y * y, z * z
                xy, xz, yz = x * y, x * z, y * z
                wx, wy, wz = w * x, w * y, w * z
                Rb[0, 0] = 1 - 2 * (yy + zz)
                Rb[0, 1] = 2 * (xy - wz)
                Rb[0, 2] = 2 * (xz + wy)
                Rb[1, 0] = 2 * (xy + wz)
                Rb[1, 1] = 1 - 2 * (xx + zz)
                Rb[1, 2] = 2 * (yz - wx)
                Rb[2, 0] = 2 * (xz - wy)
                Rb[2, 1] = 2 * (yz + wx)
                Rb[2, 2] = 1 - 2 * (xx + yy)
                for r in range(3):
                    for s in range(3):
                        R[r, s] = Rb[r, 0] * grot[g, 0, s] + Rb[r, 1] * grot[g, 1, s] \
                            + Rb[r, 2] * grot[g, 2, s]
                for r in range(3):
                    p = xpos[t, b, r] + (Rb[r, 0] * gpos[g, 0] + Rb[r, 1] * gpos[g, 1]
                                         + Rb[r, 2] * gpos[g, 2])
                    c[r] = p + (R[r, 0] * gc[g, 0] + R[r, 1] * gc[g, 1] + R[r, 2] * gc[g, 2])
                    h[r] = abs(R[r, 0]) * gh[g, 0] + abs(R[r, 1]) * gh[g, 1] \
                        + abs(R[r, 2]) * gh[g, 2]
                kind = gtype[g]
                rad = gsize[g, 0]
                if kind == 2:
                    for r in range(3):
                        h[r] = rad
                elif kind == 4:
                    for r in range(3):
                        h[r] = np.sqrt(R[r, 0] ** 2 * gsize[g, 0] ** 2
                                       + R[r, 1] ** 2 * gsize[g, 1] ** 2
                                       + R[r, 2] ** 2 * gsize[g, 2] ** 2)
                elif kind == 3:
                    for r in range(3):
                        h[r] = abs(R[r, 2]) * gsize[g, 1] + rad
                elif kind == 5:
                    for r in range(3):
                        ax = R[r, 2]
                        h[r] = abs(ax) * gsize[g, 1] + rad * np.sqrt(max(1 - ax ** 2, 0.0))
                for r in range(3):
                    lo[r] = min(lo[r], c[r] - h[r])
                    hi[r] = max(hi[r], c[r] + h[r])
            j = obj[i]
            for r in range(3):
                X[t, j, 13 + r] = lo[r]
                X[t, j, 16 + r] = hi[r]


@numba.njit(cache=True, nogil=True)
def world_sample(i, time, xpos, xquat, cvel, com, t_buf, xpos_buf, xquat_buf, cvel_buf,
                 com_buf):  # pragma: no cover - compiled
    """Copy one sample (the bodies' rows ``xpos`` (nb, 3), ``xquat`` (nb, 4), ``cvel``
    (nb, 6), ``com`` (nb, 3)) into row ``i`` of the chunk buffers; one call for the five
    copies of a step.
    """
    t_buf[i] = time
    for b in range(xpos.shape[0]):
        for q in range(3):
            xpos_buf[i, b, q] = xpos[b, q]
            com_buf[i, b, q] = com[b, q]
        for q in range(4):
            xquat_buf[i, b, q] = xquat[b, q]
        for q in range(6):
            cvel_buf[i, b, q] = cvel[b, q]
