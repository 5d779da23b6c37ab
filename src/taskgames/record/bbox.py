"""World-axis-aligned bounding boxes of objects from their bodies' poses, vectorised over time."""

from __future__ import annotations

import mujoco
import numpy as np

from taskgames.record.kernels import geom_boxes, sphere_boxes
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


def contiguous_index(ids: np.ndarray) -> slice | np.ndarray:
    """A slice where ``ids`` is a contiguous increasing range (a view instead of a gather)."""
    ids = np.asarray(ids, np.int64)
    if ids.size and np.array_equal(ids, np.arange(ids[0], ids[0] + ids.size)):
        return slice(int(ids[0]), int(ids[0]) + ids.size)
    return ids


class ObjectBoxes:
    """Computes each object's world AABB over its geoms from body positions and orientations.

    Spheres, capsules, cylinders, ellipsoids and boxes get their exact world AABB; other geoms
    (meshes, height fields, planes) the world AABB of their local ``geom_aabb`` box, which
    encloses them. Objects made of one sphere at their root's origin (particles) are the root
    position plus or minus the radius, without any rotation.

    Parameters
    ----------
    model : mujoco.MjModel
    objects : ObjectMap
    body_offset : int
        Index of the first body in the pose arrays passed to :meth:`fill`.
    """

    def __init__(self, model: mujoco.MjModel, objects: ObjectMap, body_offset: int = 0):
        n = len(objects)
        geoms = np.flatnonzero(objects.geom_object >= 0)
        geoms = geoms[np.argsort(objects.geom_object[geoms], kind="stable")]
        obj = objects.geom_object[geoms]
        count = np.bincount(obj, minlength=n)
        centred = ((model.geom_type[geoms] == _G.mjGEOM_SPHERE)
                   & ~np.any(model.geom_pos[geoms] != 0, axis=1)
                   & (model.geom_bodyid[geoms] == objects.roots[obj]))
        single = centred & (count[obj] == 1)
        self._sphere_obj = contiguous_index(obj[single])
        self._sphere_r = model.geom_size[geoms[single], 0][None, :, None]
        self._empty_obj = contiguous_index(np.flatnonzero(count == 0))
        # For the compiled path: spheres and point boxes (radius 0) of objects without geoms.
        empty = np.flatnonzero(count == 0)
        self._point_obj = np.r_[obj[single], empty].astype(np.int64)
        self._point_r = np.r_[model.geom_size[geoms[single], 0], np.zeros(empty.size)]
        g = geoms[~single]
        gobj = obj[~single]
        # Objects welded to the world (no joint on the way, not mocap) never move: their boxes
        # are computed from one sample per chunk and repeated (skipping work while nothing
        # moves; the table and the pancake maker are most of a kitchen's geoms).
        fixed = (model.body_weldid == 0) & (model.body_mocapid < 0)
        moving = np.zeros(n, bool)
        np.logical_or.at(moving, gobj, ~fixed[model.geom_bodyid[g]])
        self._groups = [_GeomGroup(model, g[sel], gobj[sel], body_offset, static)
                        for static, sel in ((False, moving[gobj]), (True, ~moving[gobj]))
                        if sel.any()]

    def fill(self, lo: np.ndarray, hi: np.ndarray, xpos: np.ndarray, xquat: np.ndarray,
             root_pos: np.ndarray) -> None:
        """Write the objects' world AABBs into ``lo`` and ``hi``.

        Parameters
        ----------
        lo, hi : ndarray, shape (T, n_objects, 3)
            Output (may be views into a larger array).
        xpos : ndarray, shape (T, nb, 3)
        xquat : ndarray, shape (T, nb, 4)
            Body poses (rows from ``body_offset`` on).
        root_pos : ndarray, shape (T, n_objects, 3)
            The objects' positions; objects without geoms get a point box there.
        """
        if not isinstance(self._sphere_obj, slice) or self._sphere_obj.stop:
            c = root_pos[:, self._sphere_obj]
            lo[:, self._sphere_obj] = c - self._sphere_r
            hi[:, self._sphere_obj] = c + self._sphere_r
        if not isinstance(self._empty_obj, slice) or self._empty_obj.stop:
            lo[:, self._empty_obj] = root_pos[:, self._empty_obj]
            hi[:, self._empty_obj] = root_pos[:, self._empty_obj]
        T = xpos.shape[0]
        for grp in self._groups:
            if grp.static:
                glo, ghi = grp.boxes(xpos[:1], xquat[:1])
                lo[:, grp.obj] = glo
                hi[:, grp.obj] = ghi
            else:
                lo[:, grp.obj], hi[:, grp.obj] = grp.boxes(xpos[:T], xquat[:T])


    def fill_states(self, k: int, X: np.ndarray, xpos: np.ndarray, xquat: np.ndarray,
                    roots: np.ndarray) -> None:
        """Write the objects' world AABBs into columns 13:19 of ``X`` (compiled; the same
        floats as :meth:`fill`).

        Parameters
        ----------
        k : int
            Samples to fill (the first ``k`` of ``X``, ``xpos`` and ``xquat``).
        X : ndarray of float32, shape (T, n_objects, 19)
            World states (columns as ``WORLD_SCHEMA`` after ``obj``).
        xpos : ndarray, shape (T, nb, 3)
        xquat : ndarray, shape (T, nb, 4)
            Body poses (rows from ``body_offset`` on).
        roots : ndarray of int, shape (n_objects,)
            The objects' root bodies, as rows of ``xpos``.
        """
        sphere_boxes(k, xpos, roots, self._point_obj, self._point_r, X)
        for grp in self._groups:
            if grp.static:
                grp.fill_states(1, X, xpos, xquat)
                X[1:k, grp.obj, 13:] = X[:1, grp.obj, 13:]
            else:
                grp.fill_states(k, X, xpos, xquat)


class _GeomGroup:
    """The geoms of some objects whose boxes are computed from their bodies' poses."""

    def __init__(self, model: mujoco.MjModel, g: np.ndarray, gobj: np.ndarray,
                 body_offset: int, static: bool):
        self.static = static
        self.obj = np.unique(gobj)
        self._gen_starts = np.searchsorted(gobj, self.obj)
        self._gen_body = contiguous_index(model.geom_bodyid[g] - body_offset)
        self._gen_pos = model.geom_pos[g]
        self._gen_rot = quat_to_mat(model.geom_quat[g])
        self._gen_c = model.geom_aabb[g, :3]
        self._gen_h = model.geom_aabb[g, 3:]
        self._gen_type = model.geom_type[g]
        self._gen_size = model.geom_size[g]
        self._body_ids = (model.geom_bodyid[g] - body_offset).astype(np.int64)
        self._type_ids = self._gen_type.astype(np.int64)
        self._starts = self._gen_starts.astype(np.int64)
        self._obj_ids = self.obj.astype(np.int64)

    def fill_states(self, k: int, X: np.ndarray, xpos: np.ndarray, xquat: np.ndarray) -> None:
        """Boxes of the group's objects for the first ``k`` samples into columns 13:19 of
        ``X`` (T, n_objects, 19) (compiled; the floats of :meth:`boxes`).
        """
        geom_boxes(k, xpos, xquat, self._body_ids, self._gen_pos, self._gen_rot, self._gen_c,
                   self._gen_h, self._type_ids, self._gen_size, self._starts, self._obj_ids, X)

    def boxes(self, xpos: np.ndarray, xquat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of the group's objects, each shape (T, n_group_objects, 3)."""
        Rb = quat_to_mat(xquat[:, self._gen_body])
        p = xpos[:, self._gen_body] + np.matmul(Rb, self._gen_pos[:, :, None])[..., 0]
        R = np.matmul(Rb, self._gen_rot)
        c = p + np.matmul(R, self._gen_c[:, :, None])[..., 0]
        h = np.matmul(np.abs(R), self._gen_h[:, :, None])[..., 0]
        self._exact_half(R, h)
        return (np.minimum.reduceat(c - h, self._gen_starts, axis=1),
                np.maximum.reduceat(c + h, self._gen_starts, axis=1))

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
