"""What SAIL models of a task, and how a prediction becomes a result.

A :class:`Outputs` names the task's expensive outputs (one GP each), reads
them from a true evaluation, and turns the GPs' predictions back into a
:class:`~udqd.tasks.TaskResult` the archive can take, under the
upper-confidence bound of the acquisition (κ > 0) or the mean alone (κ = 0).

- :class:`ObjectiveOutputs`, any task: the objective, and the measures
  too unless the task computes them cheaply with ``measures(solutions)``
  (a plain :class:`~udqd.tasks.FunctionTask` counts as expensive in both, as
  in Hagg's SPHEN).
- :class:`AirfoilOutputs`, the airfoil: log cD and cL as SAIL's PARSEC
  domain, the objective computed from them by the task's own drag fitness
  with the shape's area; measures (the upper crest, genes 1 and 2) and the
  geometric validity are cheap. A batch is one Rust call
  (:class:`udqd._core.AirfoilSurrogate`: the PARSEC geometry, both GPs and
  the drag fitness), since the acquisition map asks for tens of thousands
  of predictions per round.

The spread enters as ``mean ± κ · std``: κ multiplies the *standard
deviation*, not the variance as SAIL's code does (``muCoef · mean −
varCoef · s²``). The standard deviation has the output's own units, so κ
means "this many standard deviations of optimism" on every output and
every scale of it; a variance weight changes meaning when an output is
rescaled (log cD in SAIL) and rewards uncertainty quadratically, which
swamps the mean far from the data and barely counts near it.
"""

from __future__ import annotations

import numpy as np

from .. import _core
from ..tasks.base import TaskResult


def cheap_measures(task):
    """``task.measures`` when the task computes its measures without the solver, else None."""
    fn = getattr(task, "measures", None)
    return fn if callable(fn) else None


class Outputs:
    """The modelled outputs of a task (subclass per kind of task).

    ``names``: one per GP; ``with_std``: which of them the acquisition
    needs the spread of (the others are predicted by their mean only, which
    costs n·d per point instead of n²).
    """

    names: tuple = ()
    with_std: tuple = ()
    #: :meth:`feasible` tells exactly which solutions the task would refuse
    #: (then SAIL models no validity).
    cheap_validity: bool = False

    def __init__(self, task):
        self.task = task

    def targets(self, solutions, result: TaskResult) -> np.ndarray:
        """The modelled outputs (N, len(names)) of evaluated, valid solutions."""
        raise NotImplementedError

    def feasible(self, solutions) -> np.ndarray | None:
        """A cheap validity mask (N,) of solutions that may be sent to the
        task, or None when only the evaluation can tell."""
        return None

    def batch_predictor(self, gps: list, kappa: float):
        """A callable ``solutions -> (TaskResult, predicted rows)`` that
        predicts a whole batch in one call (what :meth:`result` gives from
        the GPs' predictions), or None: then each GP predicts and
        :meth:`result` assembles."""
        return None

    def result(self, solutions, mean: np.ndarray, std: np.ndarray, kappa: float, feasible=None) -> TaskResult:
        """The predicted :class:`TaskResult` of ``solutions`` from the
        means (N, K) and spreads (N, K; NaN where not predicted);
        ``feasible``: :meth:`feasible`'s mask when it was already computed."""
        raise NotImplementedError

    def extra_fields(self) -> dict:
        """The per-solution extras :meth:`result` reports: each output's
        predicted mean (and spread where predicted)."""
        out = {}
        for n in self.names:
            out[f"{n}_mean"] = ((), np.float64)
            if n in self.with_std:
                out[f"{n}_std"] = ((), np.float64)
        return out

    def _extras(self, mean, std) -> dict:
        out = {}
        for i, n in enumerate(self.names):
            out[f"{n}_mean"] = mean[:, i]
            if n in self.with_std:
                out[f"{n}_std"] = std[:, i]
        return out


class ObjectiveOutputs(Outputs):
    """Model the objective, and the measures unless the task has ``measures(solutions)``."""

    def __init__(self, task):
        super().__init__(task)
        self.measures_fn = cheap_measures(task)
        m = len(task.measure_ranges)
        self.names = ("objective",) if self.measures_fn is not None else \
            ("objective",) + tuple(f"measure_{i}" for i in range(m))
        self.with_std = ("objective",)

    def targets(self, solutions, result):
        if self.measures_fn is not None:
            return result.objective[:, None].copy()
        return np.column_stack([result.objective, result.measures])

    def result(self, solutions, mean, std, kappa, feasible=None):
        sign = -1.0 if self.task.minimize else 1.0  # optimism: lower for a minimised objective
        obj = mean[:, 0] + sign * kappa * std[:, 0]
        if self.measures_fn is not None:
            meas = np.asarray(self.measures_fn(solutions), dtype=np.float64).reshape(len(solutions), -1)
        else:
            meas = mean[:, 1:]
        valid = np.isfinite(obj) & np.all(np.isfinite(meas), axis=1)
        return TaskResult(np.where(valid, obj, 0.0), np.where(valid[:, None], meas, 0.0), valid,
                          self._extras(mean, std))


class AirfoilOutputs(Outputs):
    """SAIL's airfoil model: GPs of log cD and cL; area, crests and validity from the geometry."""

    names = ("log_cd", "cl")
    with_std = ("log_cd",)
    cheap_validity = True

    def targets(self, solutions, result):
        return np.column_stack([np.log(result.extras["cd"]), result.extras["cl"]])

    def feasible(self, solutions):
        valid, area = _core.parsec_shapes(self.task.check_solutions(solutions))
        # Kept for result() on the same batch.
        self._shapes = (solutions, area)
        return valid

    def batch_predictor(self, gps, kappa):
        """The batch in one Rust call: geometry, both GPs, drag fitness."""
        log_cd, cl = gps
        if not (np.array_equal(cl.lower, log_cd.lower) and np.array_equal(cl.upper, log_cd.upper)):
            return None
        base = self.task.base
        core = _core.AirfoilSurrogate(log_cd.predictor(kappa > 0), cl.predictor(False), log_cd.lower,
                                      log_cd.upper, float(kappa), base["area"], base["cl"])

        def predict(solutions):
            x = np.ascontiguousarray(solutions, dtype=np.float64)
            obj, valid, cd_mean, cd_std, cl_mean = core.predict(x)
            meas = np.where(valid[:, None], x[:, [1, 2]], 0.0)
            extras = {"log_cd_mean": cd_mean, "log_cd_std": cd_std, "cl_mean": cl_mean}
            return TaskResult(obj, meas, valid, extras), int(np.count_nonzero(np.isfinite(cd_std)))

        return predict

    def result(self, solutions, mean, std, kappa, feasible=None):
        from ..tasks.airfoil.task import drag_fitness

        n = len(solutions)
        valid = self.feasible(solutions) if feasible is None else np.asarray(feasible, dtype=bool)
        obj = np.zeros(n)
        idx = np.flatnonzero(valid)
        if len(idx):
            base = self.task.base
            shapes = getattr(self, "_shapes", None)
            if shapes is not None and shapes[0] is solutions:
                area = shapes[1][idx]
            else:
                area = _core.parsec_shapes(self.task.check_solutions(np.asarray(solutions)[idx]))[1]
            # Optimism on drag: a lower log cD by κ standard deviations.
            cd = np.exp(mean[idx, 0] - kappa * std[idx, 0])
            with np.errstate(all="ignore"):
                obj[idx] = drag_fitness(cd, mean[idx, 1], area, base["area"], base["cl"])
        valid = valid & np.isfinite(obj)
        obj[~valid] = 0.0
        meas = np.where(valid[:, None], np.asarray(solutions)[:, [1, 2]], 0.0)
        return TaskResult(obj, meas, valid, self._extras(mean, std))


def outputs_for(task) -> Outputs:
    """The :class:`Outputs` SAIL uses for ``task``: SAIL's own for the
    airfoil, :class:`ObjectiveOutputs` for any other task."""
    from ..tasks.airfoil import Airfoil

    if isinstance(task, Airfoil):
        return AirfoilOutputs(task)
    return ObjectiveOutputs(task)
