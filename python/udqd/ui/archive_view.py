"""How the app draws an archive of any kind: where each cell sits in the
measure space, the axes' names and ranges, and a CVT archive's Voronoi
cells.

Each elite is drawn at its cell's centre in measure units (a grid cell's
middle, a CVT cell's centroid), so one picture serves every archive: a 1-D
grid is a strip, a 2-D grid the grid, a grid of more dimensions any two of
its measures (the app has a chooser), and a CVT archive its centroids over
the Voronoi edges.
"""

from __future__ import annotations

import numpy as np

#: Most CVT cells whose Voronoi edges the app draws (beyond, the centroids only).
MAX_VORONOI_CELLS = 20_000


def measure_labels(task, measure_dim: int) -> list[str]:
    """The task's names for its measures (``task.measure_labels``), else
    ``measure 0``, ``measure 1``, …"""
    labels = getattr(task, "measure_labels", None)
    if labels is not None and len(labels) == measure_dim:
        return [str(v) for v in labels]
    return [f"measure {j}" for j in range(measure_dim)]


def cell_centres(archive, cells) -> np.ndarray:
    """(n, measure_dim) centres of ``cells`` in measure units."""
    cells = np.asarray(cells, dtype=np.int64)
    if hasattr(archive, "centroids"):
        return np.asarray(archive.centroids, dtype=np.float64)[cells]
    lo, hi = archive.lower_bounds, archive.upper_bounds
    dims = np.asarray(archive.dims)
    idx = archive.int_to_grid_index(cells) if len(cells) else np.zeros((0, len(dims)), np.int64)
    return lo + (np.asarray(idx, dtype=np.float64) + 0.5) * (hi - lo) / dims


def geometry(archive, task) -> dict:
    """The archive's kind, cells, measure axes and (2-D CVT) Voronoi edges,
    as JSON-able data."""
    m = len(archive.ranges)
    out = {"kind": "cvt" if hasattr(archive, "centroids") else "grid", "cells": int(archive.cells),
           "measure_dim": m, "ranges": [[float(a), float(b)] for a, b in archive.ranges],
           "labels": measure_labels(task, m), "dims": None, "edges": None}
    if out["kind"] == "grid":
        out["dims"] = [int(d) for d in archive.dims]
    elif m == 2 and archive.cells <= MAX_VORONOI_CELLS:
        out["edges"] = voronoi_edges(np.asarray(archive.centroids, dtype=np.float64), archive.ranges)
    return out


def voronoi_edges(centroids: np.ndarray, ranges) -> list:
    """The 2-D Voronoi cells' edges inside ``ranges``, as ``[[x0, y0, x1,
    y1], ...]`` (scipy's Voronoi; the centroids are mirrored across the
    four sides so that every cell is closed by the box)."""
    from scipy.spatial import Voronoi

    (x0, x1), (y0, y1) = ranges
    c = np.asarray(centroids, dtype=np.float64)
    if len(c) < 2:
        return []
    mirrored = np.concatenate([c, c * [-1, 1] + [2 * x0, 0], c * [-1, 1] + [2 * x1, 0],
                               c * [1, -1] + [0, 2 * y0], c * [1, -1] + [0, 2 * y1]])
    try:
        vor = Voronoi(mirrored)
    except Exception:  # scipy's QhullError: degenerate centroids (all on a line)
        return []
    n = len(c)
    edges = []
    for (p, q), (a, b) in zip(vor.ridge_points, vor.ridge_vertices):
        if (p < n or q < n) and a >= 0 and b >= 0:
            va, vb = vor.vertices[a], vor.vertices[b]
            edges.append([round(float(va[0]), 6), round(float(va[1]), 6), round(float(vb[0]), 6),
                          round(float(vb[1]), 6)])
    return edges
