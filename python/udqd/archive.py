"""Old import path of the archives; use :mod:`udqd.archives`."""

from .archives import (IMPROVED, NEW, NOT_ADDED, AddStatus, ArchiveBase, ArchiveStats, CVTArchive, GridArchive,
                       from_state)

__all__ = ["AddStatus", "ArchiveBase", "ArchiveStats", "CVTArchive", "GridArchive", "IMPROVED", "NEW", "NOT_ADDED",
           "from_state"]
