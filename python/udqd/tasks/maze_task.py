"""What the two maze tasks share: a maze, a Rust core that declares the
exits/escaped extras, and the behaviour descriptors."""

from __future__ import annotations

import functools
import hashlib

import numpy as np

from ..maze import Maze
from .base import DESCRIPTOR_FIELD
from .rust_task import RustTask

#: Points per behaviour descriptor of the maze tasks (64 numbers).
DESCRIPTOR_POINTS = 32

#: What a maze task's behaviour descriptor is (docs/design.md §8):
#: ``"arc"``, the path at 32 equal steps of arc length divided by the world
#: size; ``"multiscale"``, (p(s) − p(0)) / s at 32 arc lengths s in
#: geometric progression from 1/200 to 5 world sizes (2 to 2000 units in
#: the paper's maze), so which way a path leaves the start weighs as much as
#: where it ends.
DESCRIPTORS = ("arc", "multiscale")


class MazeTask(RustTask):
    """Base of :class:`PathPlanning` and :class:`Neurocontrol`: minimised
    objective, measures = end point / world size, extras ``exits`` (N, rings)
    and ``escaped`` (N,) (declared by the Rust task), behaviour descriptors
    computed in Rust in the same evaluation (:meth:`evaluate_descriptors`:
    ``"arc"``, each path or trajectory resampled by arc length to 32 points,
    the first and last included, divided by the world size;
    ``"multiscale"``, (p(s) − p(0)) / s at 32 geometric arc lengths;
    :data:`DESCRIPTORS`)."""

    minimize = True
    descriptor_points = DESCRIPTOR_POINTS
    #: The behaviour descriptor: :data:`DESCRIPTOR_POINTS` points (x0, y0,
    #: x1, y1, ...) of the path or trajectory, of the kind
    #: :attr:`descriptor_kind` names (:data:`DESCRIPTORS`).
    descriptor_dim = 2 * DESCRIPTOR_POINTS
    #: The descriptor's kind (the constructor's ``descriptor``).
    descriptor_kind = "arc"
    #: Specs saved before the descriptor was saved with them name none: they
    #: were made with the arc-length descriptor, then the only default.
    spec_fallbacks = {"descriptor": "arc"}

    @staticmethod
    def _check_descriptor(kind) -> str:
        if kind not in DESCRIPTORS:
            raise ValueError(f"descriptor must be one of {DESCRIPTORS}, got {kind!r}")
        return kind

    @staticmethod
    def _maze(maze) -> Maze:
        maze = maze if maze is not None else Maze.multimodal()
        if not isinstance(maze, Maze):
            raise TypeError(f"maze must be a udqd.Maze, got {type(maze).__name__}")
        return maze

    #: What the measures are, for axes and the app.
    measure_labels = ("end point x / maze width", "end point y / maze height")

    def draw(self, solutions, max_points: int = 400) -> list:
        """One drawing per solution: its path or trajectory
        (:meth:`trajectories`, thinned to ``max_points``) over the maze's
        walls, in maze coordinates (y down)."""
        from ..drawing import Polylines

        p = np.asarray(self.trajectories(solutions), dtype=np.float64)
        if p.shape[1] > max_points:
            p = p[:, np.unique(np.linspace(0, p.shape[1] - 1, max_points).round().astype(int))]
        w, h = self.maze.size
        walls = tuple(np.asarray(wall, dtype=np.float64) for wall in self.maze.walls)
        return [Polylines((line,), (0.0, float(w), 0.0, float(h)), background=walls, y_down=True) for line in p]

    @functools.cached_property
    def _maze_hash(self) -> str:
        # The maze never changes; hashing its JSON on every checkpoint would.
        return hashlib.sha256(self.maze._core.to_json_str().encode()).hexdigest()[:16]

    def spec(self) -> dict:
        """What defines this task (saved with runs and checked on resume)."""
        # The descriptor is always saved (the default differs per task); a spec
        # without one was saved when arc was the only default (spec_fallbacks).
        return {"type": type(self).__name__, "maze": self._maze_hash, **self._spec_fields(),
                "descriptor": self.descriptor_kind}

    def descriptor(self, solutions, result=None) -> np.ndarray:
        """Behaviour descriptors (N, 64) of ``solutions`` (evaluates them)."""
        return self.evaluate_descriptors(solutions).extras[DESCRIPTOR_FIELD]
