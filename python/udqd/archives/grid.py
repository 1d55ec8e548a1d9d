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
from .base import (IMPROVED, NEW, NOT_ADDED, ArchiveBase, ArchiveStats, check_storage, float2,
                   parse_extra_fields)

__all__ = ["ArchiveStats", "GridArchive", "NOT_ADDED", "IMPROVED", "NEW"]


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
    ) -> None:
        solution_dim = _checks.integer(solution_dim, "solution_dim", minimum=1)
        try:
            dims_t = tuple(dims)
        except TypeError:
            raise TypeError(f"dims must be a sequence of ints, got {dims!r}") from None
        dims_t = tuple(_checks.integer(d, "every entry of dims", minimum=1) for d in dims_t)
        if not dims_t:
            raise ValueError("dims must have at least one entry")
        ranges_t = self._parse_ranges(ranges)
        fields = parse_extra_fields(extra_fields)
        check_storage(int(np.prod(dims_t, dtype=object)), solution_dim, len(dims_t), fields)
        core = ArchiveCore(solution_dim, list(dims_t), list(ranges_t), bool(minimize), float(epsilon))
        self._dims = dims_t
        self._ranges = ranges_t
        self._epsilon = float(epsilon)
        self._init_store(core, solution_dim, len(dims_t), minimize=minimize, qd_score_offset=qd_score_offset,
                         extra_fields=fields)

    @property
    def dims(self) -> tuple[int, ...]:
        return self._dims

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
        m = float2(measures, "measures", len(self._dims))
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
                  epsilon=_checks.state_float(state, "epsilon", where, minimum=0.0))
        kw.update(overrides)
        dims = np.asarray(state["dims"])
        ranges = cls._saved_ranges(state)
        if dims.ndim != 1 or dims.dtype.kind not in "iu" or len(dims) != len(ranges):
            raise ValueError(f"{where}: dims must be integers, one per measure, got {dims.dtype} {dims.shape}")
        return cls(_checks.state_int(state, "solution_dim", where, minimum=1),
                   tuple(int(d) for d in dims), ranges, **kw)

    @classmethod
    def from_data(cls, solution_dim: int, dims, ranges, data: Mapping[str, Any], **kwargs) -> "GridArchive":
        """A new archive filled by adding ``data`` (``data("dict")``-like).

        Without ``extra_fields``, every entry of ``data`` other than
        ``index``, ``objective``, ``measures``, ``solution`` and ``threshold``
        becomes an extra field with its array's dtype and row shape.
        """
        return super().from_data(solution_dim, dims, ranges, data=data, **kwargs)
