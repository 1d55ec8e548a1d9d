"""What a task is to udqd: a batch of solutions in, a :class:`TaskResult` out.

Any object with ``solution_dim``, ``lower_bounds``, ``upper_bounds``,
``minimize`` and ``evaluate(solutions) -> TaskResult`` works with
:class:`udqd.MapElites`; :class:`FunctionTask` turns a plain batch function
into one.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._checks import float_array


@dataclass
class TaskResult:
    """Per-solution results of a batch.

    ``objective`` (N,), ``measures`` (N, M), ``valid`` (N,) bool (invalid
    solutions are never inserted), and ``extras``: further per-solution arrays
    (for the maze tasks ``exits`` (N, rings) and ``escaped`` (N,)) that the
    archive stores beside each elite. Extras read as attributes too:
    ``result.exits``.
    """

    objective: np.ndarray
    measures: np.ndarray
    valid: np.ndarray
    extras: dict = field(default_factory=dict)

    def __getattr__(self, name):
        extras = self.__dict__.get("extras", {})
        if name in extras:
            return extras[name]
        raise AttributeError(f"TaskResult has no field {name!r}")

    def __len__(self) -> int:
        return len(self.objective)

    def subset(self, idx) -> "TaskResult":
        """The results of the rows ``idx`` (an index array or mask)."""
        return TaskResult(
            self.objective[idx],
            self.measures[idx],
            self.valid[idx],
            {k: v[idx] for k, v in self.extras.items()},
        )

    @staticmethod
    def concat(parts) -> "TaskResult":
        parts = list(parts)
        return TaskResult(
            np.concatenate([p.objective for p in parts]),
            np.concatenate([p.measures for p in parts]),
            np.concatenate([p.valid for p in parts]),
            {k: np.concatenate([p.extras[k] for p in parts]) for k in parts[0].extras},
        )


class Task:
    """Base class for tasks: holds the bounds and checks solution batches."""

    #: The objective is minimised (True) or maximised (False).
    minimize: bool = True
    #: Number of measures and their ranges (for the default archive).
    measure_ranges: tuple = ((0.0, 1.0), (0.0, 1.0))
    #: Per-solution extras ``{name: (shape, dtype)}``; None = find out by a probe.
    extra_fields = None

    def __init__(self, solution_dim: int, lower_bounds, upper_bounds):
        self.solution_dim = int(solution_dim)
        lo = np.broadcast_to(np.asarray(lower_bounds, dtype=np.float64), (self.solution_dim,)).copy()
        hi = np.broadcast_to(np.asarray(upper_bounds, dtype=np.float64), (self.solution_dim,)).copy()
        if not np.all(lo < hi):
            raise ValueError("every lower bound must be below its upper bound")
        self.lower_bounds, self.upper_bounds = lo, hi

    @property
    def measure_dim(self) -> int:
        return len(self.measure_ranges)

    def check_solutions(self, solutions) -> np.ndarray:
        """``solutions`` as a finite float64 (N, solution_dim) array."""
        return float_array(solutions, "solutions", ndim=2, width=self.solution_dim)

    def evaluate(self, solutions) -> TaskResult:  # pragma: no cover - interface
        raise NotImplementedError


class FunctionTask(Task):
    """A task from a plain batch function ``fn(solutions) -> (objective,
    measures)`` or ``-> dict`` with ``objective``, ``measures`` and optionally
    ``valid`` and extra per-solution arrays.

    >>> task = FunctionTask(lambda x: (np.sum(x**2, 1), x[:, :2]), 4, -1, 1,
    ...                     minimize=True, measure_ranges=((-1, 1), (-1, 1)))
    """

    def __init__(self, fn, solution_dim, lower_bounds, upper_bounds, *, minimize=True, measure_ranges=((0.0, 1.0), (0.0, 1.0))):
        super().__init__(solution_dim, lower_bounds, upper_bounds)
        if not callable(fn):
            raise TypeError("fn must be callable")
        self.fn = fn
        self.minimize = bool(minimize)
        self.measure_ranges = tuple(tuple(float(v) for v in r) for r in measure_ranges)

    def evaluate(self, solutions) -> TaskResult:
        x = self.check_solutions(solutions)
        out = self.fn(x)
        if isinstance(out, dict):
            out = dict(out)
            obj, meas = out.pop("objective"), out.pop("measures")
            valid = out.pop("valid", None)
            extras = {k: np.asarray(v) for k, v in out.items()}
        else:
            obj, meas = out
            valid, extras = None, {}
        n = len(x)
        obj = np.asarray(obj, dtype=np.float64).reshape(n)
        meas = np.asarray(meas, dtype=np.float64).reshape(n, self.measure_dim)
        valid = np.ones(n, bool) if valid is None else np.asarray(valid, bool).reshape(n)
        for k, v in extras.items():
            if len(v) != n:
                raise ValueError(f"extra field {k!r} has {len(v)} rows for {n} solutions")
        return TaskResult(obj, meas, valid, extras)
