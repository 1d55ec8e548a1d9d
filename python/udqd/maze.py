"""Mazes: the paper's multimodal maze, mazes from JSON wall polylines and
fastsim-format PBM bitmaps. Geometry and queries run in Rust (parry2d)."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from . import _core
from ._checks import float_array, positive
from ._io import atomic_write_text


class RingExits(NamedTuple):
    """Exit per ring (1-based, 0 = ends inside) and whether the path escaped."""

    exits: np.ndarray
    escaped: bool


class Ring(NamedTuple):
    """A circular ring wall: centre, centre-line radius, exits as (from, to)
    angle intervals in degrees, measured with ``atan2(dy, dx)`` in the maze
    frame (y down)."""

    center: tuple
    radius: float
    exits: list

    def exit_points(self) -> list[tuple[float, float]]:
        """The middle of each exit on the ring's centre line, as (x, y):
        where pictures put the exit numbers."""
        points = []
        for a0, a1 in self.exits:
            mid = np.deg2rad(a0 + ((a1 - a0) % 360) / 2)  # the middle of an interval that may wrap past 360
            points.append((self.center[0] + self.radius * np.cos(mid), self.center[1] + self.radius * np.sin(mid)))
        return points


class Maze:
    """A 2-D maze: world ``size`` (origin top-left, x right, y down), a
    ``start`` point, thin wall polylines (a closed one outlines solid wall)
    and optional rings that define the exit test.

    Build one with :meth:`multimodal`, :meth:`from_json`, :meth:`from_pbm`
    or the constructor.
    """

    def __init__(self, size, start, walls, rings=()):
        size = tuple(float_array(size, "size", ndim=1))
        start = tuple(float_array(start, "start", ndim=1))
        if len(size) != 2 or len(start) != 2:
            raise ValueError("size and start must be pairs of numbers")
        if isinstance(walls, np.ndarray) and walls.ndim == 2:
            raise TypeError("walls must be a list of (k, 2) arrays, one per polyline")
        if isinstance(walls, (str, bytes)) or not hasattr(walls, "__iter__"):
            raise TypeError(f"walls must be a list of (k, 2) arrays, got {type(walls).__name__}")
        # All walls cross into Rust as one flat float64 array plus the
        # length of each (one conversion, not one per wall: mazes may have
        # millions); Rust checks the values. Anything np.concatenate cannot
        # join into (P, 2) numbers goes through the per-wall checks, which
        # name the bad wall.
        points = lengths = None
        try:
            lengths = np.fromiter(map(len, walls), dtype=np.int64)
            points = np.concatenate(walls, axis=0) if len(lengths) else np.empty((0, 2))
        except (TypeError, ValueError):
            pass
        ok = (
            points is not None
            and points.ndim == 2
            and points.shape[1] == 2
            and (np.issubdtype(points.dtype, np.floating) or np.issubdtype(points.dtype, np.integer))
        )
        if ok:
            points = np.ascontiguousarray(points, dtype=np.float64)
        else:
            arrays = [float_array(w, f"wall {i}", ndim=2, width=2) for i, w in enumerate(walls)]
            lengths = np.fromiter((a.shape[0] for a in arrays), dtype=np.int64, count=len(arrays))
            points = np.concatenate(arrays) if arrays else np.empty((0, 2))
        rings = [_ring_tuple(r, i) for i, r in enumerate(rings)]
        self._core = _core.Maze(size, start, points, lengths, rings)

    @classmethod
    def _wrap(cls, core) -> "Maze":
        m = cls.__new__(cls)
        m._core = core
        return m

    @classmethod
    def multimodal(cls) -> "Maze":
        """The paper's multimodal maze (Fig. 5a): three rings of 4-unit walls
        around (200, 200) in a 400 x 400 world, three exits per ring."""
        return cls._wrap(_core.Maze.multimodal())

    @classmethod
    def from_json(cls, path) -> "Maze":
        """Load a maze written by :meth:`to_json` (or by hand): ``{"size":
        [w, h], "start": [x, y], "walls": [[[x, y], ...], ...], "rings":
        [{"center": [x, y], "radius": r, "exits": [[from, to], ...]}]}``."""
        text = Path(path).read_text()
        return cls._wrap(_core.Maze.from_json_str(text))

    @classmethod
    def from_pbm(cls, path, size=None, start=None, rings=()) -> "Maze":
        """Load a fastsim-format binary PBM (P4, 1 = wall). ``size`` is the
        world size the image spans (default: one unit per pixel), ``start``
        defaults to the centre; ``rings`` as in the constructor."""
        data = Path(path).read_bytes()
        size = None if size is None else tuple(float_array(size, "size", ndim=1))
        start = None if start is None else tuple(float_array(start, "start", ndim=1))
        rings = [_ring_tuple(r, i) for i, r in enumerate(rings)]
        return cls._wrap(_core.Maze.from_pbm_bytes(data, size, start, rings))

    def to_json(self, path) -> Path:
        """Write the maze as JSON (atomically) and return the path."""
        return atomic_write_text(path, self._core.to_json_str())

    @property
    def walls(self) -> list:
        """Wall polylines, a list of (k, 2) float arrays."""
        return self._core.walls

    @property
    def n_segments(self) -> int:
        """Number of wall segments (consecutive points of a polyline)."""
        return self._core.num_segments

    @property
    def size(self) -> tuple:
        return tuple(self._core.size)

    @property
    def start(self) -> tuple:
        return tuple(self._core.start)

    @property
    def rings(self) -> list:
        return [Ring(tuple(c), r, [tuple(e) for e in ex]) for c, r, ex in self._core.rings]

    @property
    def n_rings(self) -> int:
        return len(self._core.rings)

    def raycast(self, origins, angles, max_range=np.inf) -> np.ndarray:
        """Distance from each origin (N, 2) along each angle (N,) (radians,
        maze frame) to the first wall; ``inf`` where nothing is hit within
        ``max_range``."""
        o = float_array(origins, "origins", ndim=2, width=2, finite=False)
        a = float_array(angles, "angles", ndim=1, finite=False)
        r = float(max_range)
        if not r > 0:
            raise ValueError(f"max_range must be positive, got {max_range!r}")
        return self._core.raycast(o, a, r if np.isfinite(r) else 1e300)

    def segments_hit(self, a, b) -> np.ndarray:
        """Whether each segment a[i]–b[i] touches a wall (bool (N,))."""
        return self._core.segments_hit(
            float_array(a, "a", ndim=2, width=2, finite=False),
            float_array(b, "b", ndim=2, width=2, finite=False),
        )

    def discs_hit(self, centers, radius) -> np.ndarray:
        """Whether a disc of ``radius`` at each centre overlaps a wall."""
        centers = float_array(centers, "centers", ndim=2, width=2, finite=False)
        return self._core.discs_hit(centers, positive(radius, "radius"))

    def exits(self, trajectory) -> RingExits:
        """Exit of each ring for one trajectory (T, 2): the exit of the last
        outward crossing of the ring's circle, 0 when it ends inside."""
        t = float_array(trajectory, "trajectory", ndim=2, width=2, finite=False)
        ex, esc = self._core.exits(t[None])
        return RingExits(ex[0], bool(esc[0]))

    def exits_batch(self, trajectories):
        """Exits for a batch (N, T, 2): ``(exits (N, rings), escaped (N,))``."""
        return self._core.exits(float_array(trajectories, "trajectories", ndim=3, width=2, finite=False))

    def rasterize(self, resolution=1.0) -> np.ndarray:
        """Bool image (rows = y), ``True`` where a pixel centre is inside a wall."""
        return self._core.rasterize(positive(resolution, "resolution"))

    def __repr__(self) -> str:
        return f"Maze(size={self.size}, start={self.start}, walls={len(self.walls)}, rings={self.n_rings})"


def _ring_tuple(r, i):
    if isinstance(r, dict):
        r = (r.get("center"), r.get("radius"), r.get("exits"))
    try:
        center, radius, exits = r
        center = tuple(float(v) for v in center)
        exits = [tuple(float(v) for v in e) for e in exits]
        radius = float(radius)
    except Exception:
        raise ValueError(f"ring {i} must be (center (x, y), radius, [(from_deg, to_deg), ...])") from None
    if len(center) != 2 or any(len(e) != 2 for e in exits):
        raise ValueError(f"ring {i}: centre and every exit interval must be pairs")
    return (center, radius, exits)
