"""World-axis-aligned bounding boxes of objects from their bodies' poses, vectorised over time."""

from __future__ import annotations

import mujoco
import numpy as np

from taskgames.record.objects import ObjectMap

_G = mujoco.mjtGeom


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of unit quaternions.

    Parameters
    ----------
    q : ndarray, shape (..., 4)
        Quaternions (w, x, y, z).

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    w, x, y, z = np.moveaxis(q, -1, 0)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (yy + zz)
    R[..., 0, 1] = 2 * (xy - wz)
    R[..., 0, 2] = 2 * (xz + wy)
    R[..., 1, 0] = 2 * (xy + wz)
    R[..., 1, 1] = 1 - 2 * (xx + zz)
    R[..., 1, 2] = 2 * (yz - wx)
    R[..., 2, 0] = 2 * (xz - wy)
    R[..., 2, 1] = 2 * (yz + wx)
    R[..., 2, 2] = 1 - 2 * (xx + yy)
    return R


class ObjectBoxes:
    """Computes each object's world AABB over its geoms from body positions and orientations.

    Spheres, capsules, cylinders, ellipsoids and boxes get their exact world AABB; other geoms
    (meshes, height fields, planes) the world AABB of their local ``geom_aabb`` box, which
    encloses them. Spheres at their body's origin (particles) skip the rotation entirely.

    Parameters
    ----------
    model : mujoco.MjModel
    objects : ObjectMap
    body_offset : int
        Index of the first body in the pose arrays passed to :meth:`boxes`.
    """

    def __init__(self, model: mujoco.MjModel, objects: ObjectMap, body_offset: int = 0):
        self.n_objects = len(objects)
        geoms = np.flatnonzero(objects.geom_object >= 0)
        geoms = geoms[np.argsort(objects.geom_object[geoms], kind="stable")]
        obj = objects.geom_object[geoms]
        body = model.geom_bodyid[geoms] - body_offset
        gtype = model.geom_type[geoms]
        size = model.geom_size[geoms]
        centred = (gtype == _G.mjGEOM_SPHERE) & ~np.any(model.geom_pos[geoms] != 0, axis=1)
        self._order = np.r_[np.flatnonzero(centred), np.flatnonzero(~centred)]
        inv = np.empty_like(self._order)
        inv[self._order] = np.arange(self._order.size)
        # Reduce geoms per object in object order; _gather puts them in that order.
        self._gather = inv
        self._sph_body = body[centred]
        self._sph_r = size[centred, 0]
        g = ~centred
        self._gen_body = body[g]
        self._gen_pos = model.geom_pos[geoms][g]
        self._gen_rot = quat_to_mat(model.geom_quat[geoms][g])
        aabb = model.geom_aabb[geoms][g]
        self._gen_c = aabb[:, :3]
        self._gen_h = aabb[:, 3:]
        self._gen_type = gtype[g]
        self._gen_size = size[g]
        has = np.bincount(obj, minlength=self.n_objects) > 0
        self._has_geoms = has
        self._starts = np.searchsorted(obj, np.flatnonzero(has))
        self._obj_with = np.flatnonzero(has)
        self._n_geoms = geoms.size

    def boxes(self, xpos: np.ndarray, xquat: np.ndarray, root_pos: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """World AABBs of the objects.

        Parameters
        ----------
        xpos : ndarray, shape (T, nb, 3)
        xquat : ndarray, shape (T, nb, 4)
            Body poses (rows from ``body_offset`` on).
        root_pos : ndarray, shape (T, n_objects, 3)
            Used as a point box for objects without geoms.

        Returns
        -------
        lo, hi : ndarray, shape (T, n_objects, 3)
        """
        T = xpos.shape[0]
        lo = root_pos.copy()
        hi = root_pos.copy()
        if self._n_geoms == 0:
            return lo, hi
        glo = np.empty((T, self._n_geoms, 3))
        ghi = np.empty((T, self._n_geoms, 3))
        ns = self._sph_body.size
        if ns:
            c = xpos[:, self._sph_body]
            r = self._sph_r[None, :, None]
            glo[:, :ns] = c - r
            ghi[:, :ns] = c + r
        if self._gen_body.size:
            Rb = quat_to_mat(xquat[:, self._gen_body])
            p = xpos[:, self._gen_body] + np.einsum("tgij,gj->tgi", Rb, self._gen_pos)
            R = np.einsum("tgij,gjk->tgik", Rb, self._gen_rot)
            c = p + np.einsum("tgij,gj->tgi", R, self._gen_c)
            h = np.einsum("tgij,gj->tgi", np.abs(R), self._gen_h)
            self._exact_half(R, h)
            glo[:, ns:] = c - h
            ghi[:, ns:] = c + h
        glo = glo[:, self._gather]
        ghi = ghi[:, self._gather]
        lo[:, self._obj_with] = np.minimum.reduceat(glo, self._starts, axis=1)
        hi[:, self._obj_with] = np.maximum.reduceat(ghi, self._starts, axis=1)
        return lo, hi

    def _exact_half(self, R: np.ndarray, h: np.ndarray) -> None:
        """Replace the box bound by the exact half extents where the geom type allows."""
        t, s = self._gen_type, self._gen_size
        for kind in (_G.mjGEOM_SPHERE, _G.mjGEOM_CAPSULE, _G.mjGEOM_CYLINDER,
                     _G.mjGEOM_ELLIPSOID):
            m = np.flatnonzero(t == kind)
            if not m.size:
                continue
            r = s[m, 0][None, :, None]
            if kind == _G.mjGEOM_SPHERE:
                h[:, m] = r
            elif kind == _G.mjGEOM_ELLIPSOID:
                h[:, m] = np.sqrt(np.einsum("tgij,gj->tgi", R[:, m] ** 2, s[m] ** 2))
            else:
                axis = R[:, m][..., 2]  # the local z axis in world coordinates (T, g, 3)
                half_len = s[m, 1][None, :, None]
                if kind == _G.mjGEOM_CAPSULE:
                    h[:, m] = np.abs(axis) * half_len + r
                else:
                    h[:, m] = np.abs(axis) * half_len + r * np.sqrt(
                        np.clip(1 - axis**2, 0, None))
