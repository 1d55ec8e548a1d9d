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

from typing import Any, Mapping

import numpy as np

from .. import _checks
from .._core import ArchiveCore, CentroidIndex
from .base import ArchiveBase, check_storage, float2, parse_extra_fields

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


class CVTArchive(ArchiveBase):
    """An archive whose cells are the Voronoi cells of ``centroids``.

    Args:
        solution_dim: number of genes of a solution.
        cells: number of centroids (ignored when ``custom_centroids`` is given).
        ranges: ``(lower, upper)`` of each measure dimension (where k-means
            draws its samples; measures outside still go to the nearest cell).
        minimize: lower objectives are better (default: higher is better).
        qd_score_offset: as in :class:`~udqd.GridArchive`.
        extra_fields: as in :class:`~udqd.GridArchive`.
        custom_centroids: an (cells, measure_dim) array of centroids to use.
        samples: points k-means clusters (pyribs's default 100 000).
        seed: seed of the samples and of k-means.
        k_means_kwargs: passed to ``sklearn.cluster.KMeans``.
    """

    format = "udqd.CVTArchive/1"

    def __init__(self, solution_dim: int, cells: int, ranges, *, minimize: bool = False,
                 qd_score_offset: float = 0.0, extra_fields=None, custom_centroids=None,
                 samples: int = 100_000, seed=None, k_means_kwargs=None) -> None:
        solution_dim = _checks.integer(solution_dim, "solution_dim", minimum=1)
        ranges_t = self._parse_ranges(ranges)
        if not ranges_t or not all(np.isfinite(lo) and np.isfinite(hi) and lo < hi for lo, hi in ranges_t):
            raise ValueError(f"ranges must be finite (lower, upper) pairs with lower < upper, got {ranges_t}")
        fields = parse_extra_fields(extra_fields)
        if custom_centroids is None:
            cells = _checks.integer(cells, "cells", minimum=1)
            check_storage(cells, solution_dim, len(ranges_t), fields, "cells")
            centroids = kmeans_centroids(cells, ranges_t, samples=_checks.integer(samples, "samples", minimum=1), seed=seed,
                                         k_means_kwargs=k_means_kwargs)
        else:
            centroids = np.ascontiguousarray(
                _checks.float_array(custom_centroids, "custom_centroids", ndim=2, width=len(ranges_t)))
            if len(centroids) == 0:
                raise ValueError("custom_centroids must hold at least one centroid")
            check_storage(len(centroids), solution_dim, len(ranges_t), fields, "custom_centroids")
        self._index = CentroidIndex(centroids)
        self._ranges = ranges_t
        core = ArchiveCore.cvt(solution_dim, self._index, bool(minimize))
        self._init_store(core, solution_dim, len(ranges_t), minimize=minimize, qd_score_offset=qd_score_offset,
                         extra_fields=fields)

    @property
    def centroids(self) -> np.ndarray:
        """The centroids, (cells, measure_dim)."""
        return self._index.centroids()

    def __repr__(self) -> str:
        kind = "min" if self._minimize else "max"
        return (f"CVTArchive(solution_dim={self._solution_dim}, cells={self.cells}, ranges={self._ranges}, "
                f"{kind}, {len(self)}/{self.cells} elites)")

    def index_of(self, measures) -> np.ndarray:
        """The nearest centroid (int64) of each row of ``measures``."""
        return self._index.index_of(float2(measures, "measures", self._measure_dim))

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
                  qd_score_offset=_checks.state_float(state, "qd_score_offset", where))
        kw.update(overrides)
        return cls(_checks.state_int(state, "solution_dim", where, minimum=1), len(centroids), cls._saved_ranges(state),
                   custom_centroids=centroids, **kw)
