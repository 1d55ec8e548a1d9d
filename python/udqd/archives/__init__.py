"""Archives: where MAP-Elites keeps one elite per cell.

:class:`GridArchive` (a regular grid) and :class:`CVTArchive` (Voronoi cells
of centroids) share :class:`ArchiveBase`; :func:`from_state` rebuilds any of
them from its saved state; ``archive.geometry`` (:mod:`.geometry`) says where
its cells are, for plots. A new archive subclasses :class:`ArchiveBase`
(see docs/design.md, "Where to extend").
"""

from .base import IMPROVED, NEW, NOT_ADDED, AddStatus, ArchiveBase, ArchiveStats, EmptyArchiveError, from_state
from .cvt import CVTArchive, kmeans_centroids
from .geometry import CellGeometry, CVTGeometry, GridGeometry
from .grid import GridArchive

__all__ = ["AddStatus", "ArchiveBase", "ArchiveStats", "CVTArchive", "CVTGeometry", "CellGeometry", "EmptyArchiveError",
           "GridArchive", "GridGeometry", "IMPROVED", "NEW", "NOT_ADDED", "from_state", "kmeans_centroids"]
