"""What the two maze tasks share: a maze, the exits/escaped extras and the
conversion of the Rust results."""

from __future__ import annotations

import functools
import hashlib

import numpy as np

from .._checks import float_array
from ..maze import Maze
from .base import BaseTask, TaskResult


class MazeTask(BaseTask):
    """Base of :class:`PathPlanning` and :class:`Neurocontrol`: minimised
    objective, measures = end point / world size, extras ``exits`` (N, rings)
    and ``escaped`` (N,)."""

    minimize = True

    @staticmethod
    def _maze(maze) -> Maze:
        maze = maze if maze is not None else Maze.multimodal()
        if not isinstance(maze, Maze):
            raise TypeError(f"maze must be a udqd.Maze, got {type(maze).__name__}")
        return maze

    def check_solutions(self, solutions) -> np.ndarray:
        """``solutions`` as a float64 (N, solution_dim) array; Rust checks
        that every value is finite."""
        return float_array(solutions, "solutions", ndim=2, width=self.solution_dim, finite=False)

    @property
    def extra_fields(self) -> dict:
        """Per-solution extras the archive keeps: ``{name: (shape, dtype)}``."""
        return {"exits": ((self.maze.n_rings,), np.int64), "escaped": ((), np.bool_)}

    @functools.cached_property
    def _maze_hash(self) -> str:
        # The maze never changes; hashing its JSON on every checkpoint would.
        return hashlib.sha256(self.maze._core.to_json_str().encode()).hexdigest()[:16]

    def spec(self) -> dict:
        """What defines this task (saved with runs and checked on resume)."""
        return {"type": type(self).__name__, "maze": self._maze_hash, **self._spec_fields()}

    @staticmethod
    def _result(d: dict) -> TaskResult:
        return TaskResult(
            d["objective"],
            d["measures"],
            d["valid"],
            {"exits": d["exits"].astype(np.int64), "escaped": d["escaped"]},
        )
