"""The authors' exit rule, as an optional second metric (off by default,
recorded in each run's ``exit_rule``).

Their analysis (``evalFirstGoal.m`` in the authors' ``phdexperiments``
repository, folder ``multimodalmaze/``) gives a trajectory the *first* ring-1
goal point (an exit's centre) that comes within 30 units of it, counting only
points from the trajectory's last point inside the ring's circle (distance
from the centre below radius − 2) onwards; 0 when none does. Planning paths
are resampled to 2000 points along the polyline first (their ``improfile``
with ``d.phenotypeLength = 2000``); robot trajectories are used as they are.
Unlike our crossing rule (docs/design.md §2) it can give an exit to a path
that ends inside ring 1 near an exit.
"""

from __future__ import annotations

import numpy as np

#: ``domain_Maze.m``: ring-1 goal points in exit order 1, 2, 3, the maze
#: centre and ring 1's diameter (103 units).
GOALS = np.array([[200.0, 150.0], [243.0, 228.0], [161.0, 225.0]])
CENTER = np.array([200.0, 200.0])
RADIUS = 103.0 / 2
THRESHOLD = 30.0
TOLERANCE = 2.0
PATH_POINTS = 2000


def resample(paths, n: int = PATH_POINTS) -> np.ndarray:
    """``n`` points equally spaced by arc length along each polyline
    (N, k, 2) → (N, n, 2), end points included."""
    p = np.asarray(paths, dtype=np.float64)
    seg = np.linalg.norm(np.diff(p, axis=1), axis=2)
    cum = np.concatenate([np.zeros((len(p), 1)), np.cumsum(seg, axis=1)], axis=1)
    out = np.empty((len(p), n, 2))
    for i in range(len(p)):
        s = np.linspace(0.0, cum[i, -1], n)
        out[i, :, 0] = np.interp(s, cum[i], p[i, :, 0])
        out[i, :, 1] = np.interp(s, cum[i], p[i, :, 1])
    return out


def first_goal_exits(trajectories, goals=GOALS, center=CENTER, radius=RADIUS,
                     threshold=THRESHOLD, tolerance=TOLERANCE) -> np.ndarray:
    """Exit (1-based, 0 = none) of each trajectory (N, T, 2) by the authors'
    first-goal rule."""
    t = np.asarray(trajectories, dtype=np.float64)
    if t.ndim != 3 or t.shape[2] != 2:
        raise ValueError(f"trajectories must have shape (N, T, 2), got {t.shape}")
    n, steps = t.shape[:2]
    r = np.linalg.norm(t - center, axis=2)
    inside = r < radius - tolerance
    # Index of the last point inside (−1: never inside, then every point counts).
    last = np.where(inside.any(axis=1), steps - 1 - np.argmax(inside[:, ::-1], axis=1), -1)
    after = np.arange(steps)[None, :] >= np.maximum(last, 0)[:, None]
    d = np.linalg.norm(t[:, :, None, :] - np.asarray(goals)[None, None], axis=3)  # (N, T, goals)
    near = (d < threshold) & after[:, :, None]
    hit = near.any(axis=2)
    first_t = np.argmax(hit, axis=1)
    # MATLAB's find over a (goals, T) matrix: earliest time, then lowest goal.
    goal = np.argmax(near[np.arange(n), first_t], axis=1) + 1
    return np.where(hit.any(axis=1), goal, 0)


def first_goal_metrics(task, archive, exit: int) -> dict:
    """``correct_first_goal`` / ``incorrect_first_goal``: the authors'
    percentages of all cells (``analysisMutrate.m``: incorrect = filled cells
    not taking ``exit``) under their exit rule."""
    sol = archive.data("dict", fields=["solution"])["solution"]
    cells = int(archive.cells)
    if not len(sol):
        return {"correct_first_goal": 0.0, "incorrect_first_goal": 0.0}
    traj = task.trajectories(sol)
    if type(task).__name__ == "PathPlanning":
        traj = resample(traj)
    ex = first_goal_exits(traj)
    hit = int((ex == int(exit)).sum())
    return {"correct_first_goal": 100.0 * hit / cells, "incorrect_first_goal": 100.0 * (len(sol) - hit) / cells}
