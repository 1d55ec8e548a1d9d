"""What a task's solution looks like: the drawings of the shop window.

A task may define ``draw(solutions) -> list`` with one drawing per solution.
A drawing is either

- :class:`Polylines`: lines in the task's own coordinates (a maze path, an
  arm's links, an airfoil's outline) with the bounds to frame them in, or
- an RGB(A) image, a ``(H, W, 3)`` or ``(H, W, 4)`` ``uint8`` array.

:func:`check_drawing` turns what a task returned into one of the two, with
a clear error for anything else, so that the pictures and the web app can
trust it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence, Union

import numpy as np

__all__ = ["Polylines", "Drawing", "check_drawing", "check_drawings", "draw", "draws", "parallel_coordinates"]


@dataclass(frozen=True)
class Polylines:
    """Lines in the task's coordinates.

    ``lines``: a sequence of ``(k, 2)`` float arrays (k ≥ 2), each drawn as
    one open polyline (repeat the first point to close it). ``bounds``:
    ``(xmin, xmax, ymin, ymax)``, the frame the drawing is shown in; the
    same bounds for every solution of a task make drawings comparable.
    ``closed``: fill the first line (an outline) where the renderer can.
    ``background``: lines drawn under the solution in a muted colour, the
    same for every solution of a task (a maze's walls; a line whose first
    and last points coincide is filled). ``y_down``: the task's y axis
    points down (a maze's rows), so renderers flip it.
    """

    lines: tuple
    bounds: tuple
    closed: bool = False
    background: tuple = ()
    y_down: bool = False

    def __post_init__(self):
        object.__setattr__(self, "lines", _checked_lines(self.lines, "polyline"))
        object.__setattr__(self, "background", _checked_lines(self.background, "background line"))
        object.__setattr__(self, "closed", bool(self.closed))
        object.__setattr__(self, "y_down", bool(self.y_down))
        b = tuple(float(v) for v in self.bounds)
        if len(b) != 4 or not all(np.isfinite(b)) or not (b[0] < b[1] and b[2] < b[3]):
            raise ValueError(f"bounds must be finite (xmin, xmax, ymin, ymax) with xmin < xmax, ymin < ymax, "
                             f"got {self.bounds!r}")
        object.__setattr__(self, "bounds", b)

    def resampled(self, max_points: int) -> "Polylines":
        """The same drawing with at most ``max_points`` points per line (evenly
        by index, ends kept): what a web page needs, not every vertex."""
        if max_points < 2:
            raise ValueError("max_points must be at least 2")
        out = []
        for a in self.lines:
            if len(a) > max_points:
                a = a[np.unique(np.linspace(0, len(a) - 1, max_points).round().astype(int))]
            out.append(a)
        return Polylines(tuple(out), self.bounds, self.closed, self.background, self.y_down)


def _checked_lines(lines, what: str) -> tuple:
    out = []
    for i, line in enumerate(lines):
        a = np.asarray(line, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != 2 or a.shape[0] < 2:
            raise ValueError(f"{what} {i} must have shape (k, 2) with k >= 2, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{what} {i} has non-finite points")
        out.append(a)
    return tuple(out)


Drawing = Union[Polylines, np.ndarray]


def check_drawing(d, i: int = 0) -> Drawing:
    """``d`` as a :class:`Polylines` or an RGB(A) ``uint8`` image, else a
    ValueError that names the solution ``i``."""
    if isinstance(d, Polylines):
        return d
    a = np.asarray(d)
    if a.ndim == 3 and a.shape[2] in (3, 4) and a.dtype == np.uint8 and a.shape[0] > 0 and a.shape[1] > 0:
        return a
    raise ValueError(f"drawing {i} must be udqd.drawing.Polylines or a (H, W, 3|4) uint8 image, "
                     f"got {type(d).__name__} {getattr(a, 'shape', '')} {getattr(a, 'dtype', '')}")


def check_drawings(drawings, n: int) -> list:
    """A task's ``draw`` output for ``n`` solutions, each checked."""
    out = list(drawings)
    if len(out) != n:
        raise ValueError(f"draw() returned {len(out)} drawings for {n} solutions")
    return [check_drawing(d, i) for i, d in enumerate(out)]


def draws(task) -> bool:
    """Whether ``task`` can draw its solutions."""
    return callable(getattr(task, "draw", None))


def draw(task, solutions) -> Optional[list]:
    """``task.draw(solutions)``, checked; ``None`` for a task that draws nothing."""
    if not draws(task):
        return None
    solutions = np.asarray(solutions, dtype=np.float64)
    return check_drawings(task.draw(solutions), len(solutions))


def parallel_coordinates(solutions, lower: Sequence[float], upper: Sequence[float]) -> list:
    """The fallback drawing of a task without ``draw``: each genome as one
    parallel-coordinates line (gene index → gene scaled to [0, 1])."""
    x = np.asarray(solutions, dtype=np.float64)
    lo, hi = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    span = np.where(hi > lo, hi - lo, 1.0)
    d = x.shape[1]
    xs = np.arange(d, dtype=np.float64) if d > 1 else np.array([0.0])
    bounds = (-0.5, max(d - 0.5, 0.5), -0.05, 1.05)
    out = []
    for row in x:
        ys = np.clip((row - lo) / span, 0.0, 1.0)
        if d == 1:
            line = np.array([[-0.4, ys[0]], [0.4, ys[0]]])
        else:
            line = np.column_stack([xs, ys])
        out.append(Polylines((line,), bounds))
    return out
