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

    def __post_init__(self):
        self.objective = np.asarray(self.objective, dtype=np.float64)
        n = self.objective.shape[0] if self.objective.ndim == 1 else -1
        if n < 0:
            raise ValueError(f"objective must have shape (N,), got {self.objective.shape}")
        self.measures = np.asarray(self.measures, dtype=np.float64)
        if self.measures.ndim != 2 or self.measures.shape[0] != n:
            raise ValueError(f"measures must have shape ({n}, M), got {self.measures.shape}")
        valid = np.asarray(self.valid)
        if valid.shape != (n,):
            raise ValueError(f"valid must have shape ({n},), got {valid.shape}")
        if valid.dtype != bool:
            if not np.all(np.isin(valid, (0, 1))):
                raise ValueError("valid must be boolean (or 0/1)")
            valid = valid.astype(bool)
        self.valid = valid
        for k, v in self.extras.items():
            if np.shape(v)[:1] != (n,):
                raise ValueError(f"extra field {k!r} must have {n} rows, got shape {np.shape(v)}")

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
        n, m = len(x), self.measure_dim
        obj = np.asarray(obj, dtype=np.float64)
        meas = np.asarray(meas, dtype=np.float64)
        if m == 1 and meas.shape == (n,):
            meas = meas[:, None]
        # Exact shapes: a reshape would silently scramble transposed measures.
        if obj.shape != (n,):
            raise ValueError(f"fn must return an objective of shape ({n},), got {obj.shape}")
        if meas.shape != (n, m):
            raise ValueError(f"fn must return measures of shape ({n}, {m}), got {meas.shape}")
        valid = np.ones(n, bool) if valid is None else valid
        return TaskResult(obj, meas, valid, extras)
