"""How the app draws an archive of any kind, from the archive's own
geometry (:mod:`udqd.archives.geometry`): where each cell sits in measure
units, the axes' names and ranges, and a CVT archive's Voronoi edges.

Each elite is drawn at its cell's centre (a grid cell's middle, a CVT
cell's centroid), so one picture serves every archive: a 1-D grid is a
strip, a 2-D grid the grid, a grid of more dimensions any two of its
measures (the app has a chooser), and a CVT archive its centroids over the
Voronoi edges.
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
    return archive.geometry.centres(np.asarray(cells, dtype=np.int64))


def geometry(archive, task) -> dict:
    """The archive's kind, cells, measure axes, a grid's ``dims`` and a
    2-D CVT archive's Voronoi ``edges``, as JSON-able data for the page."""
    g = archive.geometry
    edges = g.kind == "cvt" and g.measure_dim == 2 and g.cells <= MAX_VORONOI_CELLS
    out = g.to_dict(edges=edges)
    out.pop("centroids", None)  # the page has each elite's centre; all centroids would only weigh
    out.setdefault("dims", None)
    out["labels"] = measure_labels(task, g.measure_dim)
    if out["edges"] is not None:
        out["edges"] = np.round(np.asarray(out["edges"], dtype=np.float64), 6).tolist()
    return out
