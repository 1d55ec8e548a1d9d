"""What a task is to udqd: a batch of solutions in, a :class:`TaskResult` out.

:class:`Task` is the interface (a ``typing.Protocol``): any object with its
attributes and ``evaluate`` works with :class:`udqd.MapElites`,
:class:`udqd.DesignSession`, the CLI and the experiments. :class:`BaseTask`
implements the common parts (bounds, batch checks, the settings);
:class:`FunctionTask` turns a plain batch function into a task.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar, Mapping, Optional, Protocol, runtime_checkable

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


@dataclass(frozen=True)
class TaskSettings:
    """A task's settings for the loop: the paper's for the maze tasks (docs/design.md §5).

    The defaults are the paper's path-planning settings; the t-SNE
    perplexity (30) and the 30 x 30 grid are the paper's for both tasks and
    live only here (:mod:`udqd.udhm` reads its defaults from here too).

    ``init``, ``n_init``, ``mutation_rate``, ``batch_size``: MapElites
    defaults; ``generations`` (first iteration) and ``generations_after``
    (after a selection); ``penalty_weight``: w_p of a decision (paper
    Fig. 8); ``perplexity``: t-SNE perplexity of the similarity map;
    ``dims``: the archive grid; ``qd_score_offset``: the default archive's
    offset, for a minimised task a bound on the worst objective so that
    ``qd_score`` = Σ (offset − objective) is positive.
    """

    init: str = "normal"
    n_init: int = 2000
    mutation_rate: float = 0.05
    batch_size: int = 32
    generations: int = 1024
    generations_after: int = 1024
    penalty_weight: float = 10.0
    perplexity: float = 30.0
    dims: tuple = (30, 30)
    qd_score_offset: float = 0.0

    def map_elites_options(self) -> dict:
        """The :class:`~udqd.MapElites` keyword arguments these settings fix."""
        return {"init": self.init, "n_init": self.n_init, "mutation_rate": self.mutation_rate,
                "batch_size": self.batch_size}

    def as_dict(self) -> dict:
        return asdict(self)


#: Settings of a task that declares none.
DEFAULT_SETTINGS = TaskSettings()


@runtime_checkable
class Task(Protocol):
    """The interface of a task.

    Attributes:
        solution_dim: genes per solution.
        lower_bounds, upper_bounds: (solution_dim,) bounds of the genes.
        minimize: True when lower objectives are better.
        measure_ranges: ``((lo, hi), ...)``, one pair per measure (the
            default archive covers them).
        extra_fields: ``{name: (shape, dtype)}`` of the per-solution extras
            ``evaluate`` reports (kept beside each elite), or None to find
            them by one probe evaluation.
        settings: a :class:`TaskSettings` (MapElites defaults, w_p,
            perplexity, grid, budgets).

    Methods:
        evaluate(solutions): an (N, solution_dim) batch in, a
            :class:`TaskResult` out.
        spec(): a JSON-able dict that identifies the task (saved with runs,
            checked on resume; :func:`udqd.tasks.registry.from_spec` rebuilds
            the task from it).

    Optional: ``trajectories(solutions)`` ((N, T, 2) paths to draw) and
    ``maze`` (a :class:`udqd.Maze`) for the maze pictures; a behaviour
    descriptor for selection models in behaviour space
    (docs/design.md §8): ``descriptor_dim`` (numbers per descriptor) and
    ``evaluate_descriptors(solutions)`` (``evaluate``'s result with the
    extra ``"descriptor"`` (N, descriptor_dim), from the same evaluation).
    :class:`BaseTask` builds ``evaluate_descriptors`` from a
    ``descriptor(solutions)`` method; :class:`FunctionTask` takes a
    ``descriptor=`` function. A task without one models in genome space.
    """

    solution_dim: int
    lower_bounds: np.ndarray
    upper_bounds: np.ndarray
    minimize: bool
    measure_ranges: tuple
    extra_fields: Optional[Mapping[str, Any]]
    settings: TaskSettings

    def evaluate(self, solutions) -> TaskResult: ...

    def spec(self) -> dict: ...


#: The TaskResult extra (and archive field) that holds behaviour descriptors.
DESCRIPTOR_FIELD = "descriptor"


def descriptor_dim(task) -> int | None:
    """Numbers per behaviour descriptor of ``task``, or None when it
    declares none (then only genome-space models are possible)."""
    dim = getattr(task, "descriptor_dim", None)
    if dim is None or not callable(getattr(task, "evaluate_descriptors", None)):
        return None
    return int(dim)


def evaluate(task, solutions, *, descriptors: bool = False) -> TaskResult:
    """``task.evaluate(solutions)``, or with ``descriptors=True``
    ``task.evaluate_descriptors(solutions)`` (checked: the extra
    ``"descriptor"`` of shape (N, descriptor_dim))."""
    if not descriptors:
        return task.evaluate(solutions)
    dim = descriptor_dim(task)
    if dim is None:
        raise ValueError(f"{type(task).__name__} declares no behaviour descriptor "
                         "(descriptor_dim and evaluate_descriptors; see udqd.tasks.Task)")
    res = task.evaluate_descriptors(solutions)
    d = res.extras.get(DESCRIPTOR_FIELD)
    if d is None or np.shape(d) != (len(res), dim):
        raise ValueError(f"{type(task).__name__}.evaluate_descriptors must give the extra {DESCRIPTOR_FIELD!r} "
                         f"of shape ({len(res)}, {dim}), got {None if d is None else np.shape(d)}")
    return res


class _FromSettings:
    """A read-only value computed from ``settings``, on the class and on
    instances alike (``PathPlanning.default_penalty_weight`` is 10.0)."""

    def __init__(self, fn):
        self.fn = fn

    def __get__(self, obj, cls):
        return self.fn((obj if obj is not None else cls).settings)


_TASK_MEMBERS = ("solution_dim", "lower_bounds", "upper_bounds", "minimize", "measure_ranges", "extra_fields",
                 "settings", "evaluate", "spec")


def require_task(task) -> Task:
    """``task`` if it has the :class:`Task` interface, else a TypeError that
    names what is missing."""
    missing = [m for m in _TASK_MEMBERS if not hasattr(task, m)]
    if missing:
        raise TypeError(f"{type(task).__name__} is not a udqd task: it has no {', '.join(missing)} "
                        "(subclass udqd.tasks.BaseTask; see udqd.tasks.Task)")
    return task


class BaseTask:
    """Base class for tasks: holds the bounds, checks solution batches, and
    gives the :class:`Task` attributes their defaults."""

    #: The objective is minimised (True) or maximised (False).
    minimize: bool = True
    #: Number of measures and their ranges (for the default archive).
    measure_ranges: tuple = ((0.0, 1.0), (0.0, 1.0))
    #: Per-solution extras ``{name: (shape, dtype)}``; None = find out by a probe.
    extra_fields = None
    #: The task's settings; a task class sets its own (the one place they live).
    settings: ClassVar[TaskSettings] = DEFAULT_SETTINGS
    #: What a new design session in the app models the selection on:
    #: ``"genome"`` (the paper) or ``"behaviour"`` (the task's descriptors),
    #: the one the measurements support for the task (docs/results).
    model_space: ClassVar[str] = "genome"
    #: What a saved spec that lacks a field meant: ``{field: value}`` for
    #: fields that files written before the field was saved leave out
    #: (:func:`udqd.tasks.registry.saved_spec` fills them in).
    spec_fallbacks: ClassVar[Mapping[str, Any]] = {}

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

    #: MapElites options from :attr:`settings` (kept for old callers).
    map_elites_defaults = _FromSettings(TaskSettings.map_elites_options)
    #: w_p from :attr:`settings` (kept for old callers).
    default_penalty_weight = _FromSettings(lambda st: st.penalty_weight)

    def spec(self) -> dict:
        """What defines this task: its type and :meth:`_spec_fields`."""
        return {"type": type(self).__name__, **self._spec_fields()}

    def _spec_fields(self) -> dict:
        return {}

    def evaluate(self, solutions) -> TaskResult:  # pragma: no cover - interface
        raise NotImplementedError

    #: Numbers per behaviour descriptor; None = the task has none.
    descriptor_dim: Optional[int] = None

    def descriptor(self, solutions, result: TaskResult) -> np.ndarray:
        """Behaviour descriptors (N, descriptor_dim) of evaluated solutions
        (override together with ``descriptor_dim``; ``result`` is their
        evaluation, so a descriptor can be read from it)."""
        raise NotImplementedError(f"{type(self).__name__} declares no behaviour descriptor")

    def evaluate_descriptors(self, solutions) -> TaskResult:
        """:meth:`evaluate` plus the extra ``"descriptor"`` (N,
        descriptor_dim) from :meth:`descriptor`. Tasks that can summarise a
        solution's behaviour while evaluating it override this (the maze
        tasks do, in Rust)."""
        if self.descriptor_dim is None:
            raise ValueError(f"{type(self).__name__} declares no behaviour descriptor")
        x = self.check_solutions(solutions)
        res = self.evaluate(x)
        d = float_array(self.descriptor(x, res), "descriptor", ndim=2, width=int(self.descriptor_dim)) if len(x) else np.empty((0, int(self.descriptor_dim)))
        if len(d) != len(x):
            raise ValueError(f"descriptor must return {len(x)} rows, got {len(d)}")
        return TaskResult(res.objective, res.measures, res.valid, dict(res.extras, **{DESCRIPTOR_FIELD: d}))


class FunctionTask(BaseTask):
    """A task from a plain batch function ``fn(solutions) -> (objective,
    measures)`` or ``-> dict`` with ``objective``, ``measures`` and optionally
    ``valid`` and extra per-solution arrays.

    >>> task = FunctionTask(lambda x: (np.sum(x**2, 1), x[:, :2]), 4, -1, 1,
    ...                     minimize=True, measure_ranges=((-1, 1), (-1, 1)))
    """

    def __init__(self, fn, solution_dim, lower_bounds, upper_bounds, *, minimize=True,
                 measure_ranges=((0.0, 1.0), (0.0, 1.0)), settings: TaskSettings | None = None,
                 descriptor=None, descriptor_dim=None):
        super().__init__(solution_dim, lower_bounds, upper_bounds)
        if descriptor is not None and not callable(descriptor):
            raise TypeError("descriptor must be callable: fn(solutions) -> (N, D) behaviour descriptors")
        if descriptor is None and descriptor_dim is not None:
            raise TypeError("descriptor_dim needs a descriptor function")
        self.descriptor_fn = descriptor
        if settings is not None:
            if not isinstance(settings, TaskSettings):
                raise TypeError(f"settings must be a TaskSettings, got {type(settings).__name__}")
            self.settings = settings
        if not callable(fn):
            raise TypeError("fn must be callable")
        self.fn = fn
        self.minimize = bool(minimize)
        self.measure_ranges = tuple(tuple(float(v) for v in r) for r in measure_ranges)
        if descriptor is not None:
            if descriptor_dim is None:  # one probe of the midpoint
                mid = ((self.lower_bounds + self.upper_bounds) / 2)[None]
                descriptor_dim = np.shape(descriptor(mid))[-1]
            self.descriptor_dim = int(descriptor_dim)
            if self.descriptor_dim < 1:
                raise ValueError(f"descriptor_dim must be 1 or more, got {descriptor_dim!r}")

    def descriptor(self, solutions, result: TaskResult) -> np.ndarray:
        """The ``descriptor=`` function's behaviour descriptors of ``solutions``."""
        if self.descriptor_fn is None:
            return super().descriptor(solutions, result)
        return self.descriptor_fn(solutions)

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
