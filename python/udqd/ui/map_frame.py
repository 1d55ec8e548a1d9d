"""The similarity map as the designer sees it, kept in place across
illuminations.

A designer selects on the map, so it must not move under them: an elite
that was on the map keeps its coordinates, and a new elite is placed into
the existing map (openTSNE's ``TSNEEmbedding.transform`` against the fixed
map, :func:`udqd.udhm.place_on_map`) until the designer asks for a new
layout. A new layout is rotated, reflected, scaled and shifted onto the old
one (orthogonal Procrustes over the elites both share), so clusters stay
roughly where they were.
"""

from __future__ import annotations

import numpy as np

#: Fewest elites a map is made of (t-SNE and the placement need a few).
MIN_MAP_POINTS = 4


def _keys(genomes: np.ndarray) -> list[bytes]:
    """An elite's identity on the map: its genome's bytes (an elite replaced
    in its cell by a better one is a new elite)."""
    g = np.ascontiguousarray(genomes, dtype=np.float64)
    return [row.tobytes() for row in g]


def alignment(new: np.ndarray, old: np.ndarray):
    """The similarity transform (rotation or reflection, one scale, a shift)
    that moves ``new`` (n, 2) onto ``old`` (n, 2), the same elites in the
    same order, with the least squared distance (scipy's orthogonal
    Procrustes); returned as a function of (m, 2) coordinates."""
    from scipy.linalg import orthogonal_procrustes

    new, old = np.asarray(new, dtype=np.float64), np.asarray(old, dtype=np.float64)
    mn, mo = new.mean(axis=0), old.mean(axis=0)
    a, b = new - mn, old - mo
    if len(new) < 3 or not np.any(a) or not np.any(b):
        return lambda c: np.asarray(c, dtype=np.float64) - mn + mo
    r, s = orthogonal_procrustes(a, b)
    scale = s / float(np.sum(a * a))
    return lambda c: (np.asarray(c, dtype=np.float64) - mn) @ r * scale + mo


class MapFrame:
    """Coordinates of the elites on the designer's map, by genome.

    ``points`` are what the map is made of (genomes, or behaviour
    descriptors), row for row with the genomes.
    """

    def __init__(self):
        self._coords: dict[bytes, np.ndarray] = {}
        self._points: np.ndarray | None = None
        self._map: np.ndarray | None = None

    @property
    def empty(self) -> bool:
        return not self._coords

    def __len__(self) -> int:
        """How many elites the map holds (new ones are placed only on a map
        of at least :data:`MIN_MAP_POINTS`)."""
        return len(self._coords)

    def lay_out(self, genomes, points, coords, *, align_to_old: bool = True) -> np.ndarray:
        """Take a new layout ``coords`` of the elites; aligned onto the old
        one where the two share at least 3 elites. Returns the coordinates."""
        coords = np.asarray(coords, dtype=np.float64)
        keys = _keys(genomes)
        if align_to_old and self._coords:
            shared = [i for i, k in enumerate(keys) if k in self._coords]
            if len(shared) >= 3:
                old = np.array([self._coords[keys[i]] for i in shared])
                coords = alignment(coords[shared], old)(coords)
        self._remember(keys, points, coords)
        return coords

    def follow(self, genomes, points, *, seed: int = 0) -> tuple[np.ndarray, int]:
        """Coordinates for the archive's elites now: the old ones where they
        were, the new ones placed into the map. Returns the coordinates and
        how many were placed."""
        from ..udhm import place_on_map

        keys = _keys(genomes)
        points = np.asarray(points, dtype=np.float64)
        coords = np.zeros((len(keys), 2))
        new = []
        for i, k in enumerate(keys):
            c = self._coords.get(k)
            if c is None:
                new.append(i)
            else:
                coords[i] = c
        if new:
            if self._points is None or len(self._points) < MIN_MAP_POINTS:
                raise ValueError("the map has too few elites to place new ones on: lay it out first")
            coords[new] = place_on_map(points[new], self._points, self._map, seed=seed)
        self._remember(keys, points, coords)
        return coords, len(new)

    def _remember(self, keys, points, coords):
        # The map the next elites are placed on is the current archive's.
        self._coords = {k: np.array(c) for k, c in zip(keys, coords)}
        self._points = np.array(points, dtype=np.float64)
        self._map = np.array(coords, dtype=np.float64)
