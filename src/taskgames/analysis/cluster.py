"""Clustering trajectories on their DTW distance matrix.

Two methods, both on a precomputed (n, n) distance matrix:

* ``"hierarchical"`` - scipy average linkage (UPGMA) on the condensed matrix, cut into k clusters
  (``fcluster(..., criterion="maxclust")``). Deterministic.
* ``"kmedoids"`` - alternating k-medoids (Voronoi iteration) with k-medoids++ seeding and
  ``n_init`` restarts drawn from ``numpy.random.default_rng(seed)``; best total cost wins.

The number of clusters is chosen by the **mean silhouette** on the precomputed distances
(scikit-learn, ``metric="precomputed"``) over ``k in 2..6`` (capped at n - 1); the largest score
wins, the smaller k on ties. When every score is below ``min_silhouette`` (default 0.25, the usual
"no substantial structure" threshold) or there are fewer than 3 trajectories, one cluster is
reported, with the reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.spatial.distance import squareform
from sklearn.metrics import silhouette_score

from taskgames.analysis.dtw import align_to, dtw_distance_matrix, medoid_index, resample_segments

__all__ = [
    "ClusterResult",
    "hierarchical_labels",
    "kmedoids",
    "choose_k",
    "cluster_distance_matrix",
    "cluster_trajectories",
]

METHODS = ("hierarchical", "kmedoids")


@dataclass(frozen=True)
class ClusterResult:
    """Outcome of clustering n trajectories.

    Attributes
    ----------
    labels : ndarray, shape (n,)
        Cluster of each trajectory, 0..k-1, numbered by first appearance.
    k : int
    medoids : ndarray, shape (k,)
        Index of each cluster's medoid trajectory.
    silhouettes : dict
        k -> mean silhouette for every k tried (empty if none could be tried).
    criterion : str
        How k was chosen, in words.
    method : str
    distances : ndarray, shape (n, n)
    aligned : list of ndarray
        Each trajectory warped onto its cluster medoid's time axis (empty if not computed).
    centroids : list of ndarray
        Point-wise mean of each cluster's aligned trajectories, each shape (len(medoid), d).
    """

    labels: np.ndarray
    k: int
    medoids: np.ndarray
    silhouettes: dict
    criterion: str
    method: str
    distances: np.ndarray
    aligned: list = field(default_factory=list)
    centroids: list = field(default_factory=list)


def _check_square(D) -> np.ndarray:
    D = np.asarray(D, dtype=np.float64)
    if D.ndim != 2 or D.shape[0] != D.shape[1]:
        raise ValueError(f"distance matrix must be square, got shape {D.shape}")
    if not np.all(np.isfinite(D)):
        raise ValueError("distance matrix contains non-finite values")
    if not np.allclose(D, D.T):
        raise ValueError("distance matrix must be symmetric")
    return D


def _relabel(labels: np.ndarray) -> np.ndarray:
    """Number clusters 0..k-1 in order of first appearance, so results compare across methods."""
    order: dict[int, int] = {}
    for lab in labels:
        order.setdefault(int(lab), len(order))
    return np.array([order[int(lab)] for lab in labels], dtype=int)


def hierarchical_labels(D, k: int) -> np.ndarray:
    """Average-linkage clusters of distance matrix `D` (n, n) cut into at most `k` clusters."""
    D = _check_square(D)
    n = D.shape[0]
    if not 1 <= k <= n:
        raise ValueError(f"k must be in 1..{n} for {n} trajectories, got {k!r}")
    if n == 1:
        return np.zeros(1, dtype=int)
    Z = linkage(squareform(D, checks=False), method="average")
    return _relabel(fcluster(Z, t=k, criterion="maxclust"))


def kmedoids(
    D, k: int, *, seed: int = 0, n_init: int = 10, max_iter: int = 100
) -> tuple[np.ndarray, np.ndarray]:
    """k-medoids on a distance matrix.

    Returns
    -------
    labels : ndarray, shape (n,)
    medoids : ndarray, shape (k,)
        Indices into the n trajectories.
    """
    D = _check_square(D)
    n = D.shape[0]
    if not 1 <= k <= n:
        raise ValueError(f"k must be in 1..{n} for {n} trajectories, got {k!r}")
    rng = np.random.default_rng(seed)
    best: tuple[float, np.ndarray] | None = None
    for _ in range(max(1, n_init)):
        med = [int(rng.integers(n))]
        while len(med) < k:  # k-medoids++: far points are likelier seeds
            d2 = D[:, med].min(axis=1) ** 2
            p = d2 / d2.sum() if d2.sum() > 0 else np.full(n, 1.0 / n)
            med.append(int(rng.choice(n, p=p)))
        medoids = np.array(med)
        for _ in range(max_iter):
            labels = np.argmin(D[:, medoids], axis=1)
            new = medoids.copy()
            for c in range(k):
                members = np.flatnonzero(labels == c)
                if members.size:
                    new[c] = members[np.argmin(D[np.ix_(members, members)].sum(axis=1))]
            if np.array_equal(new, medoids):
                break
            medoids = new
        labels = np.argmin(D[:, medoids], axis=1)
        cost = float(D[np.arange(n), medoids[labels]].sum())
        if best is None or cost < best[0] - 1e-12:
            best = (cost, medoids.copy())
    medoids = best[1]
    labels = np.argmin(D[:, medoids], axis=1)
    relab = _relabel(labels)
    # medoids reordered to match the relabelled clusters
    order = [int(labels[np.flatnonzero(relab == c)[0]]) for c in range(relab.max() + 1)]
    return relab, medoids[order]


def _labels_for(D, k, method, seed):
    if method == "hierarchical":
        return hierarchical_labels(D, k)
    if method == "kmedoids":
        return kmedoids(D, k, seed=seed)[0]
    raise ValueError(f"method must be one of {METHODS}, got {method!r}")


def choose_k(
    D,
    *,
    k_range=range(2, 7),
    method: str = "hierarchical",
    seed: int = 0,
    min_silhouette: float = 0.25,
) -> tuple[int, dict, str]:
    """Pick the number of clusters by the mean silhouette on the precomputed distances.

    Returns
    -------
    k : int
    scores : dict
        k -> mean silhouette, for every k tried.
    criterion : str
        The rule and why this k, in words (for the report).
    """
    D = _check_square(D)
    n = D.shape[0]
    ks = [k for k in k_range if 2 <= k <= n - 1]
    if not ks:
        return 1, {}, f"one cluster: silhouette needs at least 3 trajectories, got {n}"
    if np.allclose(D, 0):
        return 1, {}, "one cluster: all trajectories are identical under DTW"
    scores = {}
    for k in ks:
        labels = _labels_for(D, k, method, seed)
        if len(np.unique(labels)) < 2:
            continue
        scores[k] = float(silhouette_score(D, labels, metric="precomputed"))
    if not scores:
        return 1, {}, "one cluster: no cut produced two or more clusters"
    best_k = max(scores, key=lambda k: (scores[k], -k))
    rule = (
        f"mean silhouette on the DTW distance matrix, k in {ks[0]}..{ks[-1]}, "
        f"largest wins (smaller k on ties)"
    )
    if scores[best_k] < min_silhouette:
        return 1, scores, (
            f"one cluster: best silhouette {scores[best_k]:.2f} (k={best_k}) is below "
            f"{min_silhouette}; {rule}"
        )
    return best_k, scores, f"k={best_k} (silhouette {scores[best_k]:.2f}); {rule}"


def cluster_distance_matrix(
    D, *, k: int | None = None, method: str = "hierarchical", seed: int = 0, **choose_kwargs
) -> ClusterResult:
    """Cluster trajectories given their distance matrix `D` (n, n); k chosen by `choose_k`."""
    D = _check_square(D)
    n = D.shape[0]
    if n == 0:
        raise ValueError("no trajectories to cluster (empty distance matrix)")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if k is None:
        k, scores, criterion = choose_k(D, method=method, seed=seed, **choose_kwargs)
    else:
        scores, criterion = {}, f"k={k} given by the caller"
    if k == 1:
        labels = np.zeros(n, dtype=int)
    else:
        labels = _labels_for(D, k, method, seed)
    k = int(labels.max()) + 1
    medoids = np.array(
        [
            (m := np.flatnonzero(labels == c))[medoid_index(D[np.ix_(m, m)])]
            for c in range(k)
        ],
        dtype=int,
    )
    return ClusterResult(labels, k, medoids, scores, criterion, method, D)


def cluster_trajectories(
    trajectories,
    *,
    k: int | None = None,
    method: str = "hierarchical",
    seed: int = 0,
    window: int | None = None,
    **choose_kwargs,
) -> ClusterResult:
    """DTW distance matrix, clustering, and alignment of each trajectory onto its cluster medoid.

    Parameters
    ----------
    trajectories : sequence of array_like, each shape (n_i, d)
        Already resampled (see `taskgames.analysis.dtw.resample`); or a list of
        ``(episode_id, times, positions)`` segments, which are resampled at 20 Hz first.
    """
    trajs = list(trajectories)
    if trajs and isinstance(trajs[0], tuple) and len(trajs[0]) == 3:
        trajs = resample_segments(trajs)
    D = dtw_distance_matrix(trajs, window=window)
    res = cluster_distance_matrix(D, k=k, method=method, seed=seed, **choose_kwargs)
    aligned = [
        align_to(trajs[res.medoids[c]], t, window=window)
        for t, c in zip(trajs, res.labels, strict=True)
    ]
    centroids = [
        np.mean([aligned[i] for i in np.flatnonzero(res.labels == c)], axis=0)
        for c in range(res.k)
    ]
    return ClusterResult(
        res.labels, res.k, res.medoids, res.silhouettes, res.criterion, res.method, D,
        aligned, centroids,
    )
