"""Prototypes: the classes of the similarity map, each shown by its medoid.

A designer does not want to judge 900 elites one by one; the map's clusters
are the archive's kinds of solution. *Prototype Discovery using
Quality-Diversity* (Hagg, Asteroth, Bäck, PPSN 2018) clusters the map with
DBSCAN, ``min_samples`` 4 and ε at the elbow of the sorted distances to each
point's 4th nearest neighbour (``method="dbscan"`` here). One ε splits a
sparse class of a t-SNE map while it joins dense ones, so the default is
HDBSCAN (scikit-learn) with the same ``min_samples``: DBSCAN over every ε,
keeping the clusters that last. Each cluster is represented by its medoid,
the member with the least summed distance to the others.
"""

from __future__ import annotations

import numpy as np

__all__ = ["elbow_eps", "find_prototypes"]

#: DBSCAN's minPts, the authors' choice.
MIN_SAMPLES = 4
#: The smallest class HDBSCAN reports.
MIN_CLUSTER_SIZE = 5
#: The clusterings :func:`find_prototypes` knows.
METHODS = ("hdbscan", "dbscan")


def elbow_eps(coords, min_samples: int = MIN_SAMPLES) -> float:
    """ε at the elbow of the sorted k-nearest-neighbour distances (k =
    ``min_samples``): the point of the curve farthest from the chord between
    its ends. (Written here because it is a few lines; the elbow rule is the
    authors', not a library's.)"""
    from sklearn.neighbors import NearestNeighbors

    x = np.asarray(coords, dtype=np.float64)
    if len(x) <= min_samples:
        raise ValueError(f"the elbow needs more than {min_samples} points, got {len(x)}")
    dist, _ = NearestNeighbors(n_neighbors=min_samples + 1).fit(x).kneighbors(x)
    d = np.sort(dist[:, -1])
    i = np.arange(len(d), dtype=np.float64)
    if d[-1] == d[0]:
        return float(d[0]) if d[0] > 0 else 1e-9
    # distance of each point (i, d_i) to the chord, both axes scaled to [0, 1]
    u, v = i / i[-1], (d - d[0]) / (d[-1] - d[0])
    k = int(np.argmax(u - v))
    return float(max(d[k], 1e-9))


def find_prototypes(coords, *, method: str = "hdbscan", min_samples: int = MIN_SAMPLES, eps: float | None = None):
    """Cluster the map ``coords`` (n, 2) and find each cluster's medoid.

    ``method``: ``"hdbscan"`` (the default; classes of any density, at
    least :data:`MIN_CLUSTER_SIZE` elites) or ``"dbscan"`` (the authors'
    rule, with ``eps``, default at the elbow, :func:`elbow_eps`).

    Returns ``(labels, table)``: ``labels`` (n,) the cluster of each point
    (-1: noise, in no class), and ``table`` a pandas DataFrame with one row
    per cluster, largest first: ``cluster``, ``row`` (the medoid's row in
    ``coords``), ``size``.
    """
    import pandas as pd
    from scipy.spatial.distance import cdist
    from sklearn.cluster import DBSCAN, HDBSCAN

    x = np.asarray(coords, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 2:
        raise ValueError(f"coords must have shape (n, 2), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("coords must be finite")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    min_samples = int(min_samples)
    if min_samples < 1:
        raise ValueError(f"min_samples must be at least 1, got {min_samples}")
    empty = pd.DataFrame({"cluster": np.zeros(0, np.int64), "row": np.zeros(0, np.int64),
                          "size": np.zeros(0, np.int64)})
    if len(x) <= min_samples:
        return np.full(len(x), -1, np.int64), empty
    if eps is not None and not (np.isfinite(eps) and eps > 0):
        raise ValueError(f"eps must be finite and > 0, got {eps!r}")
    if method == "hdbscan":
        labels = HDBSCAN(min_samples=min_samples, min_cluster_size=MIN_CLUSTER_SIZE,
                         copy=True).fit(x).labels_.astype(np.int64)
    else:
        eps = elbow_eps(x, min_samples) if eps is None else eps
        labels = DBSCAN(eps=float(eps), min_samples=min_samples).fit(x).labels_.astype(np.int64)
    rows = []
    for k in np.unique(labels[labels >= 0]):
        members = np.flatnonzero(labels == k)
        # medoid by summed distances, in blocks so that a big cluster needs no n x n matrix
        best, best_sum = members[0], np.inf
        for start in range(0, len(members), 2048):
            block = members[start:start + 2048]
            sums = cdist(x[block], x[members]).sum(axis=1)
            j = int(np.argmin(sums))
            if sums[j] < best_sum:
                best, best_sum = block[j], sums[j]
        rows.append((int(k), int(best), len(members)))
    if not rows:
        return labels, empty
    table = pd.DataFrame(rows, columns=["cluster", "row", "size"]).sort_values(
        ["size", "cluster"], ascending=[False, True], ignore_index=True)
    return labels, table
