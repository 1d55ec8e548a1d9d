"""Task 1 of the paper: path planning in a maze (docs/design.md §3)."""

from __future__ import annotations

import numpy as np

from .. import _core
from .._checks import integer, positive
from ..maze import Maze
from .base import TaskSettings
from .maze_task import MazeTask


#: Most way points a path may have (the Rust task's limit).
MAX_NODES = 1 << 20


class PathPlanning(MazeTask):
    """Plan a path of ``n_nodes`` way points from the maze's start.

    Genome: ``[x1..x7, y1..y7]`` in [-200, 200], offsets from the start.
    A path is valid when none of its segments touches a wall; the objective
    (minimised) is its length; the measures are its end point divided by the
    world size, clipped to [0, 1]. Extras: ``exits`` (N, rings), ``escaped``.
    Evaluation runs in Rust on all cores with the GIL released. An invalid
    path is thrown away at its first wall hit: its objective and measures are
    NaN, its exits 0 and ``escaped`` False (it can never be inserted by mistake).
    ``descriptor``: the behaviour descriptor's kind (:data:`~udqd.tasks.maze_task.DESCRIPTORS`).
    """

    #: The paper's settings (docs/design.md §5; w_p from the paper's Fig. 8;
    #: perplexity 30 and the 30 x 30 grid are the TaskSettings defaults).
    settings = TaskSettings(init="normal", n_init=2000, mutation_rate=0.05, batch_size=32, generations=8192,
                            generations_after=4096, penalty_weight=10.0,
                            # longer than any default path: 200·√2 + 6·400·√2 ≈ 3677
                            qd_score_offset=4000.0)

    def __init__(self, maze: Maze | None = None, n_nodes: int = 7, bound: float = 200.0, *,
                 descriptor: str = "arc"):
        self.maze = self._maze(maze)
        self.n_nodes = integer(n_nodes, "n_nodes", minimum=1, maximum=MAX_NODES)
        bound = positive(bound, "bound")
        self.descriptor_kind = self._check_descriptor(descriptor)
        self._task = _core.PathPlanning(self.maze._core, self.n_nodes, descriptor=self.descriptor_kind)
        super().__init__(2 * self.n_nodes, -bound, bound)

    def _spec_fields(self) -> dict:
        return {"n_nodes": self.n_nodes, "bound": float(self.upper_bounds[0])}

    def paths(self, solutions) -> np.ndarray:
        """Path points (N, n_nodes + 1, 2): the start, then the nodes."""
        return self._task.paths(self.check_solutions(solutions))

    #: Common name for what plots draw.
    def trajectories(self, solutions) -> np.ndarray:
        return self.paths(solutions)

    def __repr__(self) -> str:
        return f"PathPlanning(n_nodes={self.n_nodes}, maze={self.maze!r})"
