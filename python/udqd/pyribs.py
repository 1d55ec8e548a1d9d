"""pyribs's archives on udqd's Rust store: for pyribs code, change one import.

::

    from ribs.archives import GridArchive, CVTArchive, AddStatus   # before
    from udqd.pyribs import GridArchive, CVTArchive, AddStatus     # after

These are :class:`udqd.GridArchive` and :class:`udqd.CVTArchive` with
pyribs's defaults where udqd's differ: a batch is inserted by pyribs's rule
(every row compared with the archive as it was before the batch), ``data()``
and ``field_list`` include ``threshold``, and ``GridArchive.dims`` is an
int32 array. pyribs's schedulers, emitters and ``ribs.visualize`` take them as
they take pyribs's own archives. What still differs is listed in
docs/pyribs.md.
"""

from __future__ import annotations

import numpy as np

from .archives import AddStatus, ArchiveStats, EmptyArchiveError
from .archives import CVTArchive as _CVTArchive
from .archives import GridArchive as _GridArchive

__all__ = ["AddStatus", "ArchiveStats", "CVTArchive", "EmptyArchiveError", "GridArchive"]


class GridArchive(_GridArchive):
    """:class:`udqd.GridArchive` with pyribs's batch rule (``insertion="pyribs"``)."""

    _min_solution_dim = 0

    def __init__(self, solution_dim, dims, ranges, **kwargs) -> None:
        kwargs.setdefault("insertion", "pyribs")
        super().__init__(solution_dim, dims, ranges, **kwargs)

    @property
    def dims(self) -> np.ndarray:
        """Cells along each measure, as pyribs gives them (an int32 array)."""
        return np.array(self._dims, dtype=np.int32)


class CVTArchive(_CVTArchive):
    """:class:`udqd.CVTArchive` with pyribs's batch rule (``insertion="pyribs"``)."""

    _min_solution_dim = 0

    def __init__(self, solution_dim, centroids=None, ranges=None, **kwargs) -> None:
        kwargs.setdefault("insertion", "pyribs")
        super().__init__(solution_dim, centroids, ranges, **kwargs)
