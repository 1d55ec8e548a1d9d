"""Where an archive's cells are: each archive kind's cells, their
neighbours and how to draw them, in measure units.

``archive.geometry`` is a :class:`GridGeometry` or a :class:`CVTGeometry`.
Both answer the same questions, so a plot or the web app draws any archive
without asking which kind it is:

- :attr:`~CellGeometry.cells`, :attr:`~CellGeometry.measure_dim`,
  :attr:`~CellGeometry.ranges`;
- :meth:`~CellGeometry.centres`: where each cell sits (a grid cell's
  middle, a CVT cell's centroid);
- :meth:`~CellGeometry.neighbours`: the cells that share a face with a cell;
- :meth:`~CellGeometry.edges` and :meth:`~CellGeometry.polygons` (two
  measures): the cells' outlines, as segments or one polygon per cell;
- :meth:`~CellGeometry.to_dict`: all of it as JSON-able data.

A grid also gives its ``dims``, ``boundaries``, each cell's box and a 2-D
image of per-cell values; a CVT archive its ``centroids``.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

__all__ = ["CVTGeometry", "CellGeometry", "GridGeometry"]


def _cells_in(cells, n: int) -> np.ndarray:
    """``cells`` as int64 indices checked against ``n`` cells (None: all)."""
    if cells is None:
        return np.arange(n, dtype=np.int64)
    c = np.asarray(cells)
    if c.dtype.kind not in "iu" and not (c.size == 0 and c.dtype.kind == "f"):
        raise TypeError(f"cells must be integer cell indices, got dtype {c.dtype}")
    c = c.astype(np.int64).reshape(-1)
    if c.size and (c.min() < 0 or c.max() >= n):
        raise ValueError(f"cell indices must be in [0, {n}), got {c.min()} .. {c.max()}")
    return c


def _in_order(v: np.ndarray) -> np.ndarray:
    """A convex polygon's corners sorted by angle around their mean."""
    mid = v.mean(axis=0)
    return v[np.argsort(np.arctan2(v[:, 1] - mid[1], v[:, 0] - mid[0]))]


def _clip_to_box(poly: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """A convex polygon (k, 2), corners in order, clipped to the box
    ``lo``..``hi`` (Sutherland-Hodgman against its four sides; hand-written,
    as four half-planes are all it needs and shapely is not a dependency)."""
    pts = [np.asarray(p, dtype=np.float64) for p in poly]
    for axis, bound, keep_below in ((0, lo[0], False), (0, hi[0], True), (1, lo[1], False), (1, hi[1], True)):
        def inside(p):
            return p[axis] <= bound if keep_below else p[axis] >= bound

        out = []
        for k, cur in enumerate(pts):
            prev = pts[k - 1]
            if inside(cur) != inside(prev):  # the side crosses the bound: keep the crossing
                t = (bound - prev[axis]) / (cur[axis] - prev[axis])
                q = prev + t * (cur - prev)
                q[axis] = bound
                out.append(q)
            if inside(cur):
                out.append(cur)
        pts = out
        if not pts:
            break
    return np.array(pts, dtype=np.float64).reshape(-1, 2)


def _clip_segments(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Segments ``a``-``b`` (each (E, 2)) clipped to the box ``lo``..``hi``
    (Liang-Barsky, vectorised): ``(a', b', inside)``, ``inside`` False for a
    segment wholly outside."""
    d = b - a
    t0, t1 = np.zeros(len(a)), np.ones(len(a))
    inside = np.ones(len(a), dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis in (0, 1):
            for p, q in ((-d[:, axis], a[:, axis] - lo[axis]), (d[:, axis], hi[axis] - a[:, axis])):
                parallel = p == 0
                inside &= ~(parallel & (q < 0))
                r = q / p
                t0 = np.where(~parallel & (p < 0), np.maximum(t0, r), t0)
                t1 = np.where(~parallel & (p > 0), np.minimum(t1, r), t1)
    inside &= t0 < t1  # a segment that only touches the box is left out
    return a + t0[:, None] * d, a + t1[:, None] * d, inside


class CellGeometry:
    """Where an archive's cells are (``archive.geometry``), whatever its
    kind: :attr:`cells`, :attr:`measure_dim`, :attr:`ranges`;
    :meth:`centres` (a grid cell's middle, a CVT cell's centroid);
    :meth:`neighbours` (the cells sharing a face); :meth:`edges` and
    :meth:`polygons` (two measures: the outlines); :meth:`to_dict` (all of
    it as JSON-able data). A grid adds ``dims``, ``boundaries``,
    ``cell_bounds``, ``image`` and ``extent``; a CVT archive ``centroids``.

    Example, any 2-D archive drawn with matplotlib::

        from matplotlib.collections import LineCollection, PolyCollection

        g = archive.geometry
        d = archive.data()
        ax.add_collection(PolyCollection(g.polygons(d["index"]), array=d["objective"]))
        ax.add_collection(LineCollection(g.edges(), colors="0.8", linewidths=0.5))
    """

    #: ``"grid"`` or ``"cvt"``.
    kind: str = ""

    def __init__(self, ranges: Sequence[tuple[float, float]]):
        self._ranges = tuple((float(a), float(b)) for a, b in ranges)

    @property
    def cells(self) -> int:
        """Number of cells."""
        raise NotImplementedError

    @property
    def measure_dim(self) -> int:
        return len(self._ranges)

    @property
    def ranges(self) -> tuple[tuple[float, float], ...]:
        """``(lower, upper)`` of each measure."""
        return self._ranges

    def centres(self, cells=None) -> np.ndarray:
        """(n, measure_dim) float64 centres of ``cells`` (default: all, in
        cell order)."""
        raise NotImplementedError

    def neighbours(self, cell: int) -> np.ndarray:
        """The cells (int64, ascending) that share a face with ``cell``."""
        raise NotImplementedError

    def edges(self) -> np.ndarray:
        """(E, 2, 2) float64 segments ``[[x0, y0], [x1, y1]]`` that outline
        every cell inside the ranges (two measures only), e.g. for
        matplotlib's ``LineCollection``."""
        raise NotImplementedError

    def polygons(self, cells=None) -> list[np.ndarray]:
        """One (k, 2) float64 polygon per cell of ``cells`` (default: all),
        its corners in order, clipped to the ranges (two measures only)."""
        raise NotImplementedError

    def _check_cell(self, cell) -> int:
        if isinstance(cell, (bool, np.bool_)) or not isinstance(cell, (int, np.integer)):
            raise TypeError(f"cell must be an integer cell index, got {type(cell).__name__}")
        if not 0 <= int(cell) < self.cells:
            raise ValueError(f"cell must be in [0, {self.cells}), got {cell}")
        return int(cell)

    def _check_2d(self, what: str) -> None:
        if self.measure_dim != 2:
            raise ValueError(f"{what} are drawn for archives with 2 measures, this one has {self.measure_dim}")

    def to_dict(self, edges: bool = True) -> dict[str, Any]:
        """JSON-able: ``kind``, ``cells``, ``measure_dim``, ``ranges``, and
        ``edges`` (``[[x0, y0, x1, y1], ...]``; two measures and ``edges``
        only, else None), plus the kind's own entries (a grid's ``dims``, a
        CVT archive's ``centroids``)."""
        return {"kind": self.kind, "cells": int(self.cells), "measure_dim": self.measure_dim,
                "ranges": [[a, b] for a, b in self._ranges],
                "edges": self.edges().reshape(-1, 4).tolist() if edges and self.measure_dim == 2 else None}


class GridGeometry(CellGeometry):
    """A regular grid: ``dims[i]`` equal intervals along measure ``i``.

    Cells are numbered row-major over the measures (pyribs's
    ``grid_to_int_index``): cell ``(i, j)`` of a 2-D grid is
    ``i * dims[1] + j``. Neighbours share a face (one step along one
    measure; no diagonals)."""

    kind = "grid"

    def __init__(self, dims: Sequence[int], ranges: Sequence[tuple[float, float]]):
        super().__init__(ranges)
        self._dims = tuple(int(d) for d in dims)
        if len(self._dims) != len(self._ranges):
            raise ValueError(f"dims has {len(self._dims)} entries but ranges {len(self._ranges)}")

    @property
    def dims(self) -> tuple[int, ...]:
        """Cells along each measure."""
        return self._dims

    @property
    def cells(self) -> int:
        return int(np.prod(self._dims))

    @property
    def boundaries(self) -> list[np.ndarray]:
        """Per measure, the ``dims[i] + 1`` cell edges."""
        return [np.linspace(lo, hi, d + 1) for d, (lo, hi) in zip(self._dims, self._ranges)]

    def grid_index(self, cells=None) -> np.ndarray:
        """(n, measure_dim) int64 grid coordinates of ``cells``."""
        c = _cells_in(cells, self.cells)
        return np.asarray(np.unravel_index(c, self._dims), dtype=np.int64).T.reshape(len(c), len(self._dims))

    def cell_bounds(self, cells=None) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)``, each (n, measure_dim): the box of each cell."""
        g = self.grid_index(cells).astype(np.float64)
        lo = np.array([a for a, _ in self._ranges])
        width = (np.array([b for _, b in self._ranges]) - lo) / np.array(self._dims)
        return lo + g * width, lo + (g + 1) * width

    def centres(self, cells=None) -> np.ndarray:
        lo, hi = self.cell_bounds(cells)
        return (lo + hi) / 2

    def neighbours(self, cell: int) -> np.ndarray:
        g = self.grid_index([self._check_cell(cell)])[0]
        out = []
        for axis, d in enumerate(self._dims):
            for step in (-1, 1):
                h = g.copy()
                h[axis] += step
                if 0 <= h[axis] < d:
                    out.append(int(np.ravel_multi_index(tuple(h), self._dims)))
        return np.unique(np.array(out, dtype=np.int64))

    def edges(self) -> np.ndarray:
        self._check_2d("edges")
        (x0, x1), (y0, y1) = self._ranges
        bx, by = self.boundaries
        vertical = [[[x, y0], [x, y1]] for x in bx]
        horizontal = [[[x0, y], [x1, y]] for y in by]
        return np.array(vertical + horizontal, dtype=np.float64)

    def polygons(self, cells=None) -> list[np.ndarray]:
        self._check_2d("polygons")
        lo, hi = self.cell_bounds(cells)
        return [np.array([[a[0], a[1]], [b[0], a[1]], [b[0], b[1]], [a[0], b[1]]]) for a, b in zip(lo, hi)]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x0, x1, y0, y1)`` of a 2-D grid, as matplotlib's ``imshow``
        takes it (with ``origin="lower"``)."""
        self._check_2d("images")
        (x0, x1), (y0, y1) = self._ranges
        return x0, x1, y0, y1

    def image(self, cells, values) -> np.ndarray:
        """A 2-D grid's cells as an image: (dims[1], dims[0]) float64, row
        ``j`` for the ``j``-th interval of measure 1 and column ``i`` for
        measure 0's, ``values`` at ``cells`` and NaN elsewhere. Draw it with
        ``imshow(..., origin="lower", extent=geometry.extent)``."""
        self._check_2d("images")
        c = _cells_in(cells, self.cells)
        v = np.asarray(values, dtype=np.float64).reshape(-1)
        if v.shape != c.shape:
            raise ValueError(f"values must hold one number per cell ({len(c)}), got {v.shape[0]}")
        img = np.full(self.cells, np.nan)
        img[c] = v
        return img.reshape(self._dims).T

    def to_dict(self, edges: bool = True) -> dict[str, Any]:
        """:meth:`CellGeometry.to_dict` with ``dims``."""
        return dict(super().to_dict(edges), dims=list(self._dims))

    def __repr__(self) -> str:
        return f"GridGeometry(dims={self._dims}, ranges={self._ranges})"


class CVTGeometry(CellGeometry):
    """The Voronoi cells of a set of centroids: a measure vector belongs to
    its nearest centroid (Euclidean).

    Neighbours are the cells whose Voronoi regions share a face, i.e. the
    centroids joined in their Delaunay triangulation (scipy's Qhull; its cost
    grows fast with the number of measures, so it is meant for a few). The
    outlines (two measures) are the Voronoi cells (scipy's Qhull) clipped to
    the ranges; a cell wholly outside them (its centroid outside) has an
    empty polygon."""

    kind = "cvt"

    def __init__(self, centroids, ranges: Sequence[tuple[float, float]]):
        super().__init__(ranges)
        c = np.array(centroids, dtype=np.float64)
        if c.ndim != 2 or c.shape[1] != len(self._ranges) or len(c) == 0:
            raise ValueError(f"centroids must have shape (cells, {len(self._ranges)}), got {c.shape}")
        c.setflags(write=False)
        self._centroids = c
        self._neighbours: list[np.ndarray] | None = None
        self._voronoi = None
        self._polygons: list[np.ndarray] | None = None
        self._edges: np.ndarray | None = None

    @property
    def centroids(self) -> np.ndarray:
        """(cells, measure_dim) float64 centroids (read-only)."""
        return self._centroids

    @property
    def cells(self) -> int:
        return len(self._centroids)

    def centres(self, cells=None) -> np.ndarray:
        return self._centroids[_cells_in(cells, self.cells)].copy()

    def neighbours(self, cell: int) -> np.ndarray:
        cell = self._check_cell(cell)
        if self._neighbours is None:
            self._neighbours = self._delaunay_neighbours()
        return self._neighbours[cell].copy()

    def _delaunay_neighbours(self) -> list[np.ndarray]:
        c, n = self._centroids, self.cells
        if n == 1:
            return [np.zeros(0, dtype=np.int64)]
        if self.measure_dim == 1:  # on a line, the neighbours are the next centroids either side
            order = np.argsort(c[:, 0], kind="stable")
            out = [[] for _ in range(n)]
            for a, b in zip(order[:-1], order[1:]):
                out[a].append(b)
                out[b].append(a)
            return [np.unique(np.array(v, dtype=np.int64)) for v in out]
        from scipy.spatial import Delaunay

        if n <= self.measure_dim + 1:  # too few points for a triangulation: each touches every other
            return [np.delete(np.arange(n, dtype=np.int64), i) for i in range(n)]
        try:
            tri = Delaunay(c)
        except Exception:  # scipy's QhullError: centroids on a lower-dimensional plane; joggle them
            tri = Delaunay(c, qhull_options="QJ")
        indptr, indices = tri.vertex_neighbor_vertices
        return [np.sort(indices[indptr[i]:indptr[i + 1]]).astype(np.int64) for i in range(n)]

    def _bounded_voronoi(self):
        """The Voronoi diagram of the centroids and four far corners (as
        pyribs's heatmap builds it), so that every centroid's region is
        bounded; built once."""
        if self._voronoi is None:
            from scipy.spatial import Voronoi

            lo, hi = self._box()
            span = hi - lo
            far = np.array([hi + span * 1000, lo + span * [-1000, 1001], lo - span * 1000, lo + span * [1001, -1000]])
            pts = np.concatenate([self._centroids, far])
            try:
                self._voronoi = Voronoi(pts)
            except Exception:  # scipy's QhullError: repeated centroids; joggle them
                self._voronoi = Voronoi(pts, qhull_options="QJ")
        return self._voronoi

    def _box(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array([a for a, _ in self._ranges]), np.array([b for _, b in self._ranges])

    def _clipped_cells(self) -> list[np.ndarray]:
        """Every cell's polygon inside the ranges (built once)."""
        if self._polygons is None:
            vor, (lo, hi) = self._bounded_voronoi(), self._box()
            self._polygons = [_clip_to_box(_in_order(vor.vertices[vor.regions[vor.point_region[i]]]), lo, hi)
                              for i in range(self.cells)]
        return self._polygons

    def edges(self) -> np.ndarray:
        """The borders between cells inside the ranges, then the ranges'
        four sides."""
        self._check_2d("edges")
        if self._edges is None:
            vor, (lo, hi), n = self._bounded_voronoi(), self._box(), self.cells
            rp, rv = np.asarray(vor.ridge_points), np.asarray(vor.ridge_vertices)
            keep = (rp < n).all(axis=1) & (rv >= 0).all(axis=1)  # borders of two centroids' cells
            a, b = vor.vertices[rv[keep, 0]], vor.vertices[rv[keep, 1]]
            a, b, inside = _clip_segments(a, b, lo, hi)
            (x0, y0), (x1, y1) = lo, hi
            sides = np.array([[[x0, y0], [x1, y0]], [[x1, y0], [x1, y1]], [[x1, y1], [x0, y1]], [[x0, y1], [x0, y0]]])
            self._edges = np.concatenate([np.stack([a[inside], b[inside]], axis=1), sides])
            self._edges.setflags(write=False)
        return self._edges.copy()

    def polygons(self, cells=None) -> list[np.ndarray]:
        self._check_2d("polygons")
        polys = self._clipped_cells()
        return [polys[i].copy() for i in _cells_in(cells, self.cells)]

    def to_dict(self, edges: bool = True) -> dict[str, Any]:
        """:meth:`CellGeometry.to_dict` with ``centroids``."""
        return dict(super().to_dict(edges), centroids=self._centroids.tolist())

    def __repr__(self) -> str:
        return f"CVTGeometry(cells={self.cells}, ranges={self._ranges})"
