"""A task whose evaluation lives in Rust (a ``udqd._core.Task``): the
conversion of the Rust evaluation, the extras the Rust task declares, and
the test :class:`udqd.MapElites` uses to run whole generations in Rust."""

from __future__ import annotations

from typing import Optional

import numpy as np

from .. import _core
from .._checks import float_array
from .base import DESCRIPTOR_FIELD, BaseTask, TaskResult


class RustTask(BaseTask):
    """Base of the tasks evaluated by a Rust core: set ``self._task`` (a
    ``udqd._core.Task``) in ``__init__``. :meth:`evaluate`,
    :attr:`extra_fields` and (where the core has them) behaviour
    descriptors come from the core. A subclass that keeps them as they are
    gets the one-call Rust generation in :class:`udqd.MapElites`; one that
    overrides :meth:`evaluate` keeps the Python loop."""

    _task: _core.Task
    #: Points per behaviour descriptor the core computes (None: the core
    #: has none; ``descriptor_dim`` is then the task's own business).
    descriptor_points: Optional[int] = None

    def check_solutions(self, solutions) -> np.ndarray:
        """``solutions`` as a float64 (N, solution_dim) array; Rust checks
        that every value is finite."""
        return float_array(solutions, "solutions", ndim=2, width=self.solution_dim, finite=False)

    @property
    def extra_fields(self) -> dict:
        """Per-solution extras the archive keeps, as the Rust task declares
        them: ``{name: (shape, dtype)}``."""
        return {name: (tuple(shape), np.dtype(dtype)) for name, shape, dtype in self._task.extra_fields}

    def evaluate(self, solutions) -> TaskResult:
        """Evaluate an (N, solution_dim) batch in Rust (all cores, the GIL
        released)."""
        return self._result(self._task.evaluate(self.check_solutions(solutions)))

    def evaluate_descriptors(self, solutions) -> TaskResult:
        """:meth:`evaluate` plus the extra ``"descriptor"`` (N,
        2 × :attr:`descriptor_points`), computed by the Rust task in the same
        evaluation; tasks whose core has no descriptors build it from
        :meth:`descriptor` (:class:`BaseTask`)."""
        if self.descriptor_points is None:
            return super().evaluate_descriptors(solutions)
        ev = self._task.evaluate_with_descriptors(self.check_solutions(solutions), self.descriptor_points)
        res = self._result(ev)
        res.extras[DESCRIPTOR_FIELD] = ev.descriptors
        return res

    @staticmethod
    def _result(ev: _core.Evaluation) -> TaskResult:
        return TaskResult(ev.objective, ev.measures, ev.valid, dict(ev.extras))


def generation_core(task) -> Optional[_core.Task]:
    """The Rust core (a ``udqd._core.Task``) a whole generation of ``task``
    can run on without Python: a :class:`RustTask` whose evaluation and
    extras are its core's as they are. None otherwise (a subclass or
    instance that evaluates its own way keeps the Python loop)."""
    core = getattr(task, "_task", None)
    if not isinstance(task, RustTask) or not isinstance(core, _core.Task):
        return None
    if "evaluate" in vars(task) or type(task).evaluate is not RustTask.evaluate:
        return None
    declared = {name: (tuple(shape), np.dtype(dtype)) for name, shape, dtype in core.extra_fields}
    if task.extra_fields != declared or core.solution_dim != task.solution_dim:
        return None
    return core


def core_describes(task) -> bool:
    """Do ``task``'s behaviour descriptors come from its Rust core as they
    are (:meth:`RustTask.evaluate_descriptors` with descriptor points, not
    overridden)?"""
    return generation_core(task) is not None and task.descriptor_points is not None and \
        task._task.has_descriptors and "evaluate_descriptors" not in vars(task) and \
        type(task).evaluate_descriptors is RustTask.evaluate_descriptors
