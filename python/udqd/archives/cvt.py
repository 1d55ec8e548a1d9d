"""The CVT archive (Vassiliades et al. 2018): cells are the Voronoi regions
of a set of centroids in measure space.

The centroids come from k-means (scikit-learn) on points drawn uniformly in
the measure ranges, or are given. A measure vector goes to its nearest
centroid (Rust, :class:`udqd._core.CentroidIndex`); the elites live in the
same Rust store as the grid archive's, so insertion, stats and the state
round trip are those of :class:`~udqd.archives.base.ArchiveBase`. With the
same centroids and stream of solutions, the elites equal pyribs's
``ribs.archives.CVTArchive``.
"""

from __future__ import annotations

import os
import warnings
from typing import Any, Mapping

import numpy as np

from .. import _checks
from .._core import ArchiveCore, CentroidIndex
from .base import RESERVED_FIELDS, ArchiveBase
from .geometry import CVTGeometry

__all__ = ["CVTArchive", "kmeans_centroids"]


def kmeans_centroids(cells: int, ranges, *, samples: int = 100_000, seed=None, k_means_kwargs=None) -> np.ndarray:
    """``cells`` centroids: k-means (scikit-learn) on ``samples`` points drawn
    uniformly in ``ranges``. Same seed, same centroids."""
    from sklearn.cluster import KMeans

    lo = np.array([r[0] for r in ranges], dtype=np.float64)
    hi = np.array([r[1] for r in ranges], dtype=np.float64)
    if samples < cells:
        raise ValueError(f"samples ({samples}) must be at least the number of cells ({cells})")
    rng = np.random.default_rng(seed)
    x = rng.uniform(lo, hi, size=(samples, len(lo)))
    kw = dict(n_init=1, random_state=int(rng.integers(0, 2**31 - 1)))
    kw.update(k_means_kwargs or {})
    return np.ascontiguousarray(KMeans(n_clusters=cells, **kw).fit(x).cluster_centers_, dtype=np.float64)


#: pyribs's nearest-neighbour back ends; udqd answers all of them with its
#: own exact Euclidean search (Rust), so they give the same cells.
NEAREST_NEIGHBORS = ("scipy_kd_tree", "brute_force", "sklearn_nn")


def _check_euclidean(kdtree_query_kwargs, sklearn_nn_kwargs) -> None:
    """Refuse pyribs's options for another distance than Euclidean's: udqd's
    nearest-centroid search is Euclidean only, and a silent other answer
    would be wrong."""
    p = (kdtree_query_kwargs or {}).get("p", 2)
    metric = (sklearn_nn_kwargs or {}).get("metric", "minkowski")
    sk_p = (sklearn_nn_kwargs or {}).get("p", 2)
    if p != 2 or metric not in ("minkowski", "euclidean", "l2") or (metric == "minkowski" and sk_p != 2):
        raise ValueError("udqd's CVTArchive finds the nearest centroid by Euclidean distance only; "
                         f"got kdtree_query_kwargs={kdtree_query_kwargs!r}, sklearn_nn_kwargs={sklearn_nn_kwargs!r}")


class CVTArchive(ArchiveBase):
    """An archive whose cells are the Voronoi cells of ``centroids``.

    Args:
        solution_dim: number of genes of a solution (an int, or a shape).
        centroids: the number of cells (centroids from k-means), or an
            (cells, measure_dim) array of centroids, or the path of a
            ``.npy`` file holding one (pyribs's ``centroids``).
        ranges: ``(lower, upper)`` of each measure dimension (where k-means
            draws its samples; measures outside still go to the nearest cell).
        minimize: lower objectives are better (default: higher is better).
        qd_score_offset: as in :class:`~udqd.GridArchive`.
        extra_fields: as in :class:`~udqd.GridArchive`.
        samples: points k-means clusters (pyribs's default 100 000).
        seed: seed of the samples, of k-means and of the archive's own
            generator.
        k_means_kwargs: passed to ``sklearn.cluster.KMeans``.
        learning_rate, threshold_min, insertion: as in :class:`~udqd.GridArchive`.
        solution_dtype, objective_dtype, measures_dtype, dtype: as in
            :class:`~udqd.GridArchive`.
        nearest_neighbors, chunk_size, kdtree_query_kwargs, sklearn_nn_kwargs:
            pyribs's search options, accepted for its code: every back end
            gives the exact Euclidean nearest centroid (udqd's Rust search);
            another distance is refused.
        cells, custom_centroids: udqd's former names of ``centroids``
            (deprecated).
    """

    format = "udqd.CVTArchive/1"

    def __init__(self, solution_dim, centroids=None, ranges=None, *, minimize: bool = False,
                 qd_score_offset: float = 0.0, extra_fields=None, samples: int = 100_000, seed=None,
                 k_means_kwargs=None, learning_rate: float | None = None, threshold_min: float = -np.inf,
                 solution_dtype=None, objective_dtype=None, measures_dtype=None, dtype=None,
                 insertion: str = "ordered", nearest_neighbors: str = "scipy_kd_tree", chunk_size=None,
                 kdtree_query_kwargs=None, sklearn_nn_kwargs=None, cells=None, custom_centroids=None) -> None:
        if cells is not None or custom_centroids is not None:
            warnings.warn("CVTArchive's cells= and custom_centroids= are deprecated; pass centroids= "
                          "(a number of cells or an array of centroids), as pyribs does", DeprecationWarning,
                          stacklevel=2)
            if centroids is None or isinstance(centroids, (int, np.integer)) and custom_centroids is not None:
                centroids = custom_centroids if custom_centroids is not None else cells
        if centroids is None:
            raise TypeError("CVTArchive needs centroids (a number of cells or an array of centroids)")
        if ranges is None:
            raise TypeError("CVTArchive needs ranges, one (lower, upper) pair per measure")
        if nearest_neighbors not in NEAREST_NEIGHBORS:
            raise ValueError(f"nearest_neighbors must be one of {NEAREST_NEIGHBORS}, got {nearest_neighbors!r}")
        _check_euclidean(kdtree_query_kwargs, sklearn_nn_kwargs)
        sol = self._parse_solution(solution_dim, solution_dtype, dtype, objective_dtype, measures_dtype)
        ranges_t = self._parse_ranges(ranges)
        if not ranges_t or not all(np.isfinite(lo) and np.isfinite(hi) and lo < hi for lo, hi in ranges_t):
            raise ValueError(f"ranges must be finite (lower, upper) pairs with lower < upper, got {ranges_t}")
        fields = _checks.parse_extra_fields(extra_fields, RESERVED_FIELDS)
        fields_sz = fields if sol[6] == sol[2] else dict(fields, **{" solution": (sol[1], sol[3])})
        if isinstance(centroids, (str, os.PathLike)):
            centroids = np.load(centroids, allow_pickle=False)
        if np.ndim(centroids) == 0:  # a number of cells (a float or bool is a TypeError)
            n = _checks.integer(centroids, "centroids", minimum=1)
            _checks.check_storage(n, sol[6], len(ranges_t), fields_sz, "centroids")
            cents = kmeans_centroids(n, ranges_t, samples=_checks.integer(samples, "samples", minimum=1), seed=seed,
                                     k_means_kwargs=k_means_kwargs)
        else:
            arr = np.asarray(centroids)
            if arr.ndim != 2 or arr.shape[1] != len(ranges_t):
                raise ValueError(f"Expected centroids to be an array with shape (num_centroids, {len(ranges_t)}) "
                                 f"(one column per measure), got shape {arr.shape}")
            cents = np.ascontiguousarray(_checks.float_array(arr, "centroids", ndim=2, width=len(ranges_t)))
            if len(cents) == 0:
                raise ValueError("centroids must hold at least one centroid")
            _checks.check_storage(len(cents), sol[6], len(ranges_t), fields_sz, "centroids")
        self._index = CentroidIndex(cents)
        self._ranges = ranges_t
        core = ArchiveCore.cvt(sol[6], self._index, bool(minimize))
        self._init_store(core, sol[0], len(ranges_t), minimize=minimize, qd_score_offset=qd_score_offset,
                         extra_fields=fields, solution=sol, learning_rate=learning_rate,
                         threshold_min=threshold_min, insertion=insertion, seed=seed)

    @property
    def centroids(self) -> np.ndarray:
        """The centroids, (cells, measure_dim), in the measures' dtype."""
        c = self._index.centroids()
        return c if self._meas_dtype == np.float64 else c.astype(self._meas_dtype)

    @property
    def geometry(self) -> CVTGeometry:
        """The cells' geometry: centroids, Voronoi neighbours and outlines
        (:class:`~udqd.archives.geometry.CVTGeometry`; built once, its
        triangulation on first use)."""
        if getattr(self, "_geometry", None) is None:
            self._geometry = CVTGeometry(self._index.centroids(), self._ranges)
        return self._geometry

    def __repr__(self) -> str:
        kind = "min" if self._minimize else "max"
        return (f"CVTArchive(solution_dim={self._solution_dim}, cells={self.cells}, ranges={self._ranges}, "
                f"{kind}, {len(self)}/{self.cells} elites)")

    def index_of(self, measures) -> np.ndarray:
        """The nearest centroid (int64) of each row of ``measures``."""
        return self._index.index_of(self._floats_in(measures, "measures", self._meas_dtype, self._measure_dim))

    def _config_state(self) -> dict[str, np.ndarray]:
        return {
            "centroids": self.centroids,
            **self._ranges_state(),
        }

    @classmethod
    def _from_config(cls, state: Mapping[str, Any], **overrides) -> "CVTArchive":
        centroids = np.asarray(state["centroids"], dtype=np.float64)
        where = "CVTArchive state"
        kw = dict(minimize=_checks.state_bool(state, "minimize", where),
                  qd_score_offset=_checks.state_float(state, "qd_score_offset", where),
                  **cls._common_kwargs(state, where))
        kw.update(overrides)
        if centroids.ndim != 2:
            raise ValueError(f"{where}: centroids must be a 2-D array, got shape {centroids.shape}")
        return cls(cls._saved_solution_dim(state, where), centroids, cls._saved_ranges(state), **kw)
