"""Old import path of the archives; use :mod:`udqd.archives`."""

from .archives import IMPROVED, NEW, NOT_ADDED, ArchiveBase, ArchiveStats, CVTArchive, GridArchive, from_state

__all__ = ["ArchiveBase", "ArchiveStats", "CVTArchive", "GridArchive", "IMPROVED", "NEW", "NOT_ADDED", "from_state"]
