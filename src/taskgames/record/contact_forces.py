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
    ndarray, shape (6, n)
        Component-major (long rows keep numpy's inner loops long).
    """
    n = adr.size
    out = np.zeros((6, n))
    dims = np.unique(dim) if n else []
    for d in dims:
        m = slice(None) if len(dims) == 1 else np.flatnonzero(dim == d)
        a = adr[m]
        if d == 1:
            out[0, m] = efc_force[a]
        elif pyramidal:
            edges = [efc_force[a + j] for j in range(2 * (d - 1))]
            out[0, m] = np.sum(edges, axis=0)
            for i in range(d - 1):
                out[i + 1, m] = (edges[2 * i] - edges[2 * i + 1]) * friction[m, i]
        else:
            for i in range(d):
                out[i, m] = efc_force[a + i]
    return out
