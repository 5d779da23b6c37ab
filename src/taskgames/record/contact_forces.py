"""Contact forces of many contacts at once, exactly as ``mujoco.mj_contactForce`` reports them."""

from __future__ import annotations

import numpy as np


def contact_frame_forces(efc_force: np.ndarray, adr: np.ndarray, dim: np.ndarray,
                         friction: np.ndarray, pyramidal: bool) -> np.ndarray:
    """6D contact forces in the contact frame (normal, tangent 1, tangent 2, torsion, rolls).

    Vectorised ``mj_contactForce``: for a pyramidal cone the ``2 (dim - 1)`` pyramid edge forces
    are decoded as ``mju_decodePyramid`` does, for an elliptic cone the ``dim`` rows are copied.

    Parameters
    ----------
    efc_force : ndarray, shape (n_efc,)
        Constraint forces.
    adr : ndarray of int, shape (n,)
        ``contact.efc_address`` into ``efc_force`` (all >= 0).
    dim : ndarray of int, shape (n,)
        ``contact.dim`` (1, 3, 4 or 6).
    friction : ndarray, shape (n, 5)
        ``contact.friction``.
    pyramidal : bool
        ``model.opt.cone == mjCONE_PYRAMIDAL``.

    Returns
    -------
    ndarray, shape (n, 6)
    """
    n = adr.size
    out = np.zeros((n, 6))
    for d in np.unique(dim):
        m = np.flatnonzero(dim == d)
        a = adr[m]
        if d == 1:
            out[m, 0] = efc_force[a]
        elif pyramidal:
            edges = efc_force[a[:, None] + np.arange(2 * (d - 1))]
            out[m, 0] = edges.sum(axis=1)
            out[m, 1:d] = (edges[:, 0::2] - edges[:, 1::2]) * friction[m, : d - 1]
        else:
            out[m, :d] = efc_force[a[:, None] + np.arange(d)]
    return out
