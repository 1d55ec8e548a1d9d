"""Task 2 of the paper: neurocontrol of a robot in a maze (docs/design.md §4)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _core
from .._checks import float_array, positive
from ..maze import Maze
from .base import TaskSettings
from .maze_task import MazeTask


def _finite(x, name: str) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {x!r}") from None
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite, got {x!r}")
    return v


def _point(p, name: str):
    if p is None:
        return None
    a = float_array(p, name, ndim=1, width=2)
    return (float(a[0]), float(a[1]))


@dataclass(frozen=True)
class RobotParams:
    """The robot and its network's defaults (fastsim's model, Mouret &
    Doncieux 2012; docs/design.md §4)."""

    steps: int = 1000
    laser_range: float = 100.0
    gain: float = 5.0
    laser_angles_deg: tuple = (-45.0, 0.0, 45.0)
    wheel_scale: float = 2.0
    radius: float = 4.0
    wheel_distance: float = 8.0
    bound: float = 3.0


_ROBOT = RobotParams()


class Neurocontrol(MazeTask):
    """A robot driven by an Elman network, run for ``steps`` steps in a maze.

    The robot (fastsim's model, Mouret & Doncieux 2012) is a disc of
    ``radius`` 4 on a differential drive with ``wheel_distance`` 8; it follows
    exact arcs, and a step that would make the disc overlap a wall or leave
    the world is undone (sticky walls). Before each step it reads three range
    finders at ``laser_angles_deg`` (−45°, 0°, +45° from the heading, reach
    ``laser_range`` 100; ``1 − 2·d/range`` for a hit at distance d, −1 for
    none) and a home beacon at ``beacon`` (default: the maze's start), seen
    through walls, as 4 slices of 90° (+1 for the active slice, −1 for the
    others). The network (7 inputs + bias, 5 hidden, 5 context, 2 outputs,
    activation ``tanh(gain·a)``) turns the wheels by ``wheel_scale`` × its
    outputs.

    Genome: the network's 92 weights in [−3, 3], in docs/design.md §4's order
    (input+bias → hidden 0..40, context → hidden 40..65, hidden → context
    65..70, context → itself 70..75, bias → context 75..80, hidden → output
    80..90, bias → output 90..92). Every solution is valid; the objective
    (minimised) is the trajectory's length; the measures are the final
    position divided by the world size, clipped to [0, 1]. Extras: ``exits``
    (N, rings), ``escaped``. Rollouts run in Rust on all cores with the GIL
    released; the results do not depend on the number of threads.

    The paper's replicates start at the maze's start with
    ``heading_deg`` ∈ {30, 90, 150, 210, 270, 330} (y down: 270° is up).
    ``descriptor``: the behaviour descriptor's kind
    (:data:`~udqd.tasks.maze_task.DESCRIPTORS`). The default is
    ``"multiscale"``: which way a robot left the start counts as much as
    where it ended, and a behaviour model on it keeps the selected exit far
    better than on ``"arc"`` (combined variant at the paper's 1 % mutation,
    18 runs: 85.6 % correct, 11.8 % incorrect, against 64.8 / 34.2 on arc and
    39.2 / 58.4 for the paper's genome model; docs/results/open-questions.md
    §5). For the same reason the app starts a control session with the model
    on behaviour (:attr:`model_space`). A spec saved without a descriptor
    (files from before it was saved) means ``"arc"``.
    """

    #: The paper's settings (docs/design.md §5; w_p from the paper's Fig. 8;
    #: perplexity 30 and the 30 x 30 grid are the TaskSettings defaults).
    settings = TaskSettings(init="sobol", n_init=200, mutation_rate=0.01, batch_size=32, generations=2048,
                            generations_after=4096, penalty_weight=200.0,
                            # longer than any default trajectory: 1000 steps of at most wheel_scale = 2
                            qd_score_offset=2000.0)
    #: The robot's defaults (fastsim's model); the Rust core gets every value
    #: from here, explicitly.
    robot = _ROBOT
    #: The app models a control selection on behaviour (the multiscale
    #: descriptor): the genome model loses the selected exit at 1 % mutation.
    model_space = "behaviour"

    def __init__(
        self,
        maze: Maze | None = None,
        heading_deg: float = 30.0,
        steps: int = _ROBOT.steps,
        *,
        start=None,
        beacon=None,
        laser_angles_deg=_ROBOT.laser_angles_deg,
        laser_range: float = _ROBOT.laser_range,
        gain: float = _ROBOT.gain,
        wheel_scale: float = _ROBOT.wheel_scale,
        radius: float = _ROBOT.radius,
        wheel_distance: float = _ROBOT.wheel_distance,
        bound: float = _ROBOT.bound,
        descriptor: str = "multiscale",
    ):
        self.maze = self._maze(maze)
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)):
            raise TypeError(f"steps must be an integer, got {steps!r}")
        if not 0 <= steps <= 10**6:
            raise ValueError(f"steps must be between 0 and 1e6, got {steps}")
        lasers = float_array(laser_angles_deg, "laser_angles_deg", ndim=1, width=3)
        self.heading_deg = _finite(heading_deg, "heading_deg")
        self.steps = int(steps)
        self.start = _point(start, "start") or tuple(self.maze.start)
        self.beacon = _point(beacon, "beacon") or tuple(self.maze.start)
        self.laser_angles_deg = tuple(float(a) for a in lasers)
        self.descriptor_kind = self._check_descriptor(descriptor)
        self.laser_range = positive(laser_range, "laser_range")
        self.gain = _finite(gain, "gain")
        self.wheel_scale = _finite(wheel_scale, "wheel_scale")
        self.radius = positive(radius, "radius")
        self.wheel_distance = positive(wheel_distance, "wheel_distance")
        self._task = _core.Neurocontrol(
            self.maze._core,
            self.heading_deg,
            self.steps,
            start=self.start,
            beacon=self.beacon,
            laser_angles_deg=list(self.laser_angles_deg),
            laser_range=self.laser_range,
            gain=self.gain,
            wheel_scale=self.wheel_scale,
            radius=self.radius,
            wheel_distance=self.wheel_distance,
            descriptor=self.descriptor_kind,
        )
        bound = positive(bound, "bound")
        super().__init__(self._task.solution_dim, -bound, bound)

    def _spec_fields(self) -> dict:
        return {"heading_deg": self.heading_deg, "steps": self.steps, "start": list(self.start),
                "beacon": list(self.beacon), "laser_angles_deg": list(self.laser_angles_deg),
                "laser_range": self.laser_range, "gain": self.gain, "wheel_scale": self.wheel_scale,
                "radius": self.radius, "wheel_distance": self.wheel_distance,
                "bound": float(self.upper_bounds[0])}

    def trajectories(self, solutions) -> np.ndarray:
        """Robot positions (N, steps + 1, 2): the start, then after each step."""
        return self._task.trajectories(self.check_solutions(solutions))

    def sensors(self, positions, headings_deg) -> np.ndarray:
        """The network's 7 inputs (N, 7) at poses: ``positions`` (N, 2) or
        (2,), ``headings_deg`` (N,) or a number. Columns: the lasers at
        ``laser_angles_deg``, then beacon slices 0..3 (slice k covers
        [k·90°, (k+1)·90°) from the heading, towards increasing angles)."""
        single = np.ndim(positions) == 1
        p = float_array(np.atleast_2d(positions) if single else positions, "positions", ndim=2, width=2)
        h = headings_deg
        if np.ndim(h) == 0:
            h = np.full(len(p), _finite(h, "headings_deg"))
        h = float_array(h, "headings_deg", ndim=1)
        if len(h) != len(p):
            raise ValueError(f"need one heading per position, got {len(h)} headings for {len(p)} positions")
        out = self._task.sensors(p, h)
        return out[0] if single else out

    def __repr__(self) -> str:
        return f"Neurocontrol(heading_deg={self.heading_deg:g}, steps={self.steps}, maze={self.maze!r})"
