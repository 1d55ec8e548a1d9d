"""The grid archive of MAP-Elites: a regular grid over the measure space.

A measure value lands in the same cell as in pyribs's ``GridArchive`` (same
epsilon, values outside the ranges go to the edge cells). Insertion, stats
and the state round trip are those of :class:`~udqd.archives.base.ArchiveBase`.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from .. import _checks
from .._core import ArchiveCore
from .base import IMPROVED, NEW, NOT_ADDED, RESERVED_FIELDS, ArchiveBase, ArchiveStats
from .geometry import GridGeometry

__all__ = ["ArchiveStats", "GridArchive", "NOT_ADDED", "IMPROVED", "NEW"]


def threshold_free_fields(archive: ArchiveBase) -> list[str]:
    """The fields an archive's elites are re-added from."""
    return [f for f in archive.field_list if f != "threshold"]


class GridArchive(ArchiveBase):
    """A grid archive over the measure space, one elite per cell.

    Args:
        solution_dim: number of genes of a solution.
        dims: cells along each measure dimension.
        ranges: ``(lower, upper)`` of each measure dimension.
        minimize: lower objectives are better (default: higher is better).
        qd_score_offset: subtracted from (maximising) or subtracted from by
            (minimising) each objective in ``stats.qd_score``.
        extra_fields: per-solution data to keep with each elite,
            ``{name: (shape, dtype)}``, e.g.
            ``{"exits": ((3,), np.int64), "escaped": ((), bool)}``.
        epsilon: pyribs's epsilon in the cell computation.
        learning_rate, threshold_min: CMA-MAE's soft archive (pyribs's
            names and rules): with a finite ``threshold_min`` each cell keeps a
            threshold that a new solution must beat, moved towards each
            inserted objective by ``learning_rate``. Default: none (the
            threshold is the elite's objective).
        seed: seed of the archive's own generator (``sample_elites`` without
            an ``rng``).
        solution_dtype, objective_dtype, measures_dtype, dtype: pyribs's
            dtypes (default float64; ``dtype`` sets all three). Values are
            rounded to them when they go in and read back in them.
        insertion: ``"ordered"`` (udqd's rule: a batch goes in row by row)
            or ``"pyribs"`` (every row against the archive before the batch).
    """

    format = "udqd.GridArchive/1"

    def __init__(
        self,
        solution_dim: int,
        dims=(30, 30),
        ranges=((0.0, 1.0), (0.0, 1.0)),
        *,
        minimize: bool = False,
        qd_score_offset: float = 0.0,
        extra_fields=None,
        epsilon: float = 1e-6,
        learning_rate: float | None = None,
        threshold_min: float = -np.inf,
        seed=None,
        solution_dtype=None,
        objective_dtype=None,
        measures_dtype=None,
        dtype=None,
        insertion: str = "ordered",
    ) -> None:
        sol = self._parse_solution(solution_dim, solution_dtype, dtype, objective_dtype, measures_dtype)
        try:
            dims_t = tuple(dims)
        except TypeError:
            raise TypeError(f"dims must be a sequence of ints, got {dims!r}") from None
        dims_t = tuple(_checks.integer(d, "every entry of dims", minimum=1) for d in dims_t)
        if not dims_t:
            raise ValueError("dims must have at least one entry")
        ranges_t = self._parse_ranges(ranges)
        fields = _checks.parse_extra_fields(extra_fields, RESERVED_FIELDS)
        if sol[3].kind != "f" or sol[3].itemsize > 8:  # solutions beside the store count too
            fields_sz = dict(fields, **{" solution": (sol[1], sol[3])})
        else:
            fields_sz = fields
        _checks.check_storage(int(np.prod(dims_t, dtype=object)), sol[6], len(dims_t), fields_sz)
        if len(ranges_t) != len(dims_t):
            raise ValueError(f"dims (length {len(dims_t)}) and ranges (length {len(ranges_t)}) must be the same length")
        core = ArchiveCore(sol[6], list(dims_t), list(ranges_t), bool(minimize), float(epsilon))
        self._dims = dims_t
        self._ranges = ranges_t
        self._epsilon = float(epsilon)
        self._init_store(core, sol[0], len(dims_t), minimize=minimize, qd_score_offset=qd_score_offset,
                         extra_fields=fields, solution=sol, learning_rate=learning_rate,
                         threshold_min=threshold_min, insertion=insertion, seed=seed)

    @property
    def dims(self) -> tuple[int, ...]:
        return self._dims

    @property
    def boundaries(self) -> list[np.ndarray]:
        """Per measure, the ``dims[i] + 1`` cell edges (pyribs's ``boundaries``)."""
        return [np.linspace(lo, hi, d + 1) for d, (lo, hi) in zip(self._dims, self._ranges)]

    @property
    def geometry(self) -> GridGeometry:
        """The cells' geometry: centres, neighbours, outlines
        (:class:`~udqd.archives.geometry.GridGeometry`)."""
        return GridGeometry(self._dims, self._ranges)

    def grid_to_int_index(self, grid_indices) -> np.ndarray:
        """Cells (int64) of a batch of grid coordinates (N, measure_dim), row-major."""
        g = np.asarray(grid_indices)
        if g.ndim != 2 or g.shape[1] != len(self._dims):
            raise ValueError(f"grid_indices must have shape (N, {len(self._dims)}), got {g.shape}")
        if g.dtype.kind not in "iu":
            raise ValueError(f"grid_indices must be integers, got {g.dtype}")
        return np.ravel_multi_index(tuple(g.T), self._dims).astype(np.int64)

    def int_to_grid_index(self, int_indices) -> np.ndarray:
        """Grid coordinates (N, measure_dim) of a batch of cells (N,)."""
        i = np.asarray(int_indices)
        if i.ndim != 1:
            raise ValueError(f"int_indices must have shape (N,), got {i.shape}")
        return np.asarray(np.unravel_index(i, self._dims), dtype=np.int64).T.reshape(len(i), len(self._dims))

    def retessellate(self, new_dims) -> None:
        """Re-bins the elites on a grid of ``new_dims`` over the same ranges
        (pyribs's ``retessellate``): where elites now share a cell, the best
        stays (the first on ties). Not for a soft archive (its thresholds
        measure how a cell was explored; there is no rule to split them)."""
        if self._learning_rate != 1.0:
            raise ValueError("cannot retessellate an archive with a learning_rate other than 1")
        try:
            dims_t = tuple(_checks.integer(d, "every entry of new_dims", minimum=1) for d in new_dims)
        except TypeError:
            raise TypeError(f"new_dims must be a sequence of ints, got {new_dims!r}") from None
        if len(dims_t) != self._measure_dim:
            raise ValueError(f"new_dims has {len(dims_t)} dimensions, but the archive has {self._measure_dim} "
                             "measures")
        with self._lock:
            d = self.data(threshold_free_fields(self))
            _checks.check_storage(int(np.prod(dims_t, dtype=object)), self._core_width, self._measure_dim,
                          self._extra_fields)
            core = ArchiveCore(self._core_width, list(dims_t), list(self._ranges), self._minimize, self._epsilon)
            if self._insertion != "ordered" or self._soft:
                core.set_rule(self._insertion == "pyribs", self._learning_rate if self._soft else None,
                              self._threshold_min if self._soft else None)
            self._core, self._dims = core, dims_t
            self._alloc_side_stores()
            self.add(d["solution"], d["objective"], d["measures"], **{n: d[n] for n in self._extra_fields})

    @property
    def epsilon(self) -> float:
        return self._epsilon

    def __repr__(self) -> str:
        kind = "min" if self._minimize else "max"
        return (
            f"GridArchive(solution_dim={self._solution_dim}, dims={self._dims}, ranges={self._ranges}, "
            f"{kind}, {len(self)}/{self.cells} elites)"
        )

    def index_of(self, measures) -> np.ndarray:
        """Cells (int64, row-major over ``dims``) of a batch of measures."""
        m = self._floats_in(measures, "measures", self._meas_dtype, len(self._dims))
        with self._lock:
            return self._core.index_of(m)

    def _config_state(self) -> dict[str, np.ndarray]:
        return {
            "dims": np.array(self._dims, dtype=np.int64),
            **self._ranges_state(),
            "epsilon": np.array(self._epsilon, dtype=np.float64),
        }

    @classmethod
    def _from_config(cls, state: Mapping[str, Any], **overrides) -> "GridArchive":
        where = "GridArchive state"
        kw = dict(minimize=_checks.state_bool(state, "minimize", where),
                  qd_score_offset=_checks.state_float(state, "qd_score_offset", where),
                  epsilon=_checks.state_float(state, "epsilon", where, minimum=0.0),
                  **cls._common_kwargs(state, where))
        kw.update(overrides)
        dims = np.asarray(state["dims"])
        ranges = cls._saved_ranges(state)
        if dims.ndim != 1 or dims.dtype.kind not in "iu" or len(dims) != len(ranges):
            raise ValueError(f"{where}: dims must be integers, one per measure, got {dims.dtype} {dims.shape}")
        return cls(cls._saved_solution_dim(state, where), tuple(int(d) for d in dims), ranges, **kw)

    @classmethod
    def from_data(cls, solution_dim: int, dims, ranges, data: Mapping[str, Any], **kwargs) -> "GridArchive":
        """A new archive filled by adding ``data`` (``data("dict")``-like).

        Without ``extra_fields``, every entry of ``data`` other than
        ``index``, ``objective``, ``measures``, ``solution`` and ``threshold``
        becomes an extra field with its array's dtype and row shape.
        """
        return super().from_data(solution_dim, dims, ranges, data=data, **kwargs)
