"""Surrogate-assisted illumination (SAIL: Gaier, Asteroth, Mouret,
*Evolutionary Computation* 2018; the authors' code ``agaier/sail``).

Each round fits a GP per modelled output to every true evaluation so far,
illuminates the upper-confidence bound of the GPs with MAP-Elites (the
*acquisition map*), and spends ``samples_per_round`` true evaluations on
elites of that map chosen by a scrambled Sobol sequence over the measure
space. The result is the *prediction map*: MAP-Elites on the GPs' mean.
The defaults are SAIL's GECCO settings (``sail/defaultParamSet.m``,
``domains/parsec``): 50 initial samples, 10 per round, 1 000 in all, 128
children for 256 generations per acquisition map, twice the generations
for the prediction map, mutation σ 10 % of each gene's range, the
hyperparameters refitted every second round.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

from .. import _checks
from .._io import StateError, atomic_savez, load_npz
from ..archives import ArchiveBase, GridArchive, from_state
from ..map_elites import MapElites, check_task, default_archive
from ..tasks.base import BaseTask, TaskResult, TaskSettings, require_task
from ..tasks.registry import task_spec
from .gp import KERNELS, GaussianProcess
from .outputs import Outputs, outputs_for

_FORMAT = "udqd.Sail/1"
#: Sobol points drawn per try when choosing samples (SAIL draws a round's worth, then the next).
_MAX_SOBOL_TRIES = 64


class SurrogateTask(BaseTask):
    """The GPs' prediction of a task as a task of its own (what MAP-Elites
    illuminates inside SAIL): ``evaluate`` costs no true evaluation.
    ``kappa`` > 0 is the acquisition (mean ± κ · std, optimistic), 0 the
    prediction (the mean)."""

    def __init__(self, task, outputs: Outputs, gps: list, kappa: float, validity=None):
        super().__init__(task.solution_dim, task.lower_bounds, task.upper_bounds)
        self.task, self.outputs, self.gps, self.kappa = task, outputs, gps, float(kappa)
        #: A GP of validity (1 valid, 0 failed): a solution it puts below ½ is invalid.
        self.validity = validity
        self.minimize = bool(task.minimize)
        self.measure_ranges = tuple(task.measure_ranges)
        self.settings = TaskSettings(dims=task.settings.dims, qd_score_offset=task.settings.qd_score_offset)
        self.extra_fields = outputs.extra_fields()
        self.predictions = 0
        #: The outputs' one-call prediction of a batch (False: none; None: not asked yet).
        self._batch = None
        self._batch_fits: list = []

    def _spec_fields(self) -> dict:
        return {"of": task_spec(self.task), "kappa": self.kappa}

    def check_solutions(self, solutions):
        return self.task.check_solutions(solutions)

    def evaluate(self, solutions) -> TaskResult:
        x = self.check_solutions(solutions)
        fits = [gp.regressor for gp in self.gps]
        if self._batch is None or any(a is not b for a, b in zip(fits, self._batch_fits)):
            # (again after a refit of the GPs)
            self._batch = self.outputs.batch_predictor(self.gps, self.kappa) or False
            self._batch_fits = fits
        if self._batch:
            res, predicted = self._batch(x)
            self.predictions += predicted
            return res
        k = len(self.gps)
        mean = np.zeros((len(x), k))
        std = np.full((len(x), k), np.nan)
        # Only the shapes a cheap check lets through are predicted (the
        # others are invalid whatever the model says).
        ok = self.outputs.feasible(x)
        if ok is None and self.validity is not None:
            ok = self.validity.predict(x) > 0.5
        rows = np.arange(len(x)) if ok is None else np.flatnonzero(ok)
        if len(rows):
            xr = x[rows]
            for i, (name, gp) in enumerate(zip(self.outputs.names, self.gps)):
                if name in self.outputs.with_std:
                    if self.kappa > 0:
                        mean[rows, i], std[rows, i] = gp.predict(xr, return_std=True)
                    else:
                        mean[rows, i], std[rows, i] = gp.predict(xr), 0.0
                else:
                    mean[rows, i] = gp.predict(xr)
        self.predictions += len(rows)
        return self.outputs.result(x, mean, std, self.kappa, feasible=ok)


class Sail:
    """SAIL on a task whose evaluation is expensive.

    >>> sail = udqd.Sail(udqd.tasks.Airfoil(), budget=1000, seed=0)
    >>> sail.run()                       # 1 000 true evaluations
    >>> pred = sail.prediction_map()     # MAP-Elites on the GPs' mean

    Args:
        task: a :class:`~udqd.tasks.Task`. What is modelled comes from
            :func:`udqd.sail.outputs.outputs_for`: the airfoil's log cD and
            cL (as SAIL), else the objective, plus the measures unless the
            task computes them with ``measures(solutions)``.
        archive: the map (any udqd archive; default the task's grid). It
            receives every true evaluation; the acquisition and prediction
            maps are empty copies of it (same cells and ranges).
        initial_samples: valid true evaluations before the first model
            (scrambled Sobol points in the task's bounds; points a cheap
            validity check refuses are never evaluated).
        samples_per_round: valid true evaluations chosen per round.
        budget: true evaluations in all; every solution passed to the
            task's ``evaluate`` counts, valid or not, and the budget is never
            exceeded.
        kappa: the acquisition's optimism, ``mean ± κ · std`` (κ multiplies
            the standard deviation; docs/sail.md says why).
        generations, batch_size, mutation_rate: MAP-Elites on the
            acquisition per round (SAIL's 256, 128, 0.1).
        prediction_generations: MAP-Elites on the mean for the prediction
            map (default twice ``generations``, as SAIL).
        train_every: refit the GPs' hyperparameters every this many rounds
            (SAIL's 2); in between, the GPs take the new data with the
            hyperparameters kept.
        kernel: ``"rbf"`` (SAIL's squared exponential) or ``"matern52"``.
        outputs: an :class:`~udqd.sail.outputs.Outputs` to model other
            quantities than the default.
        objective_transform: as :class:`~udqd.MapElites`'s, applied in the
            acquisition and the prediction maps (a design session's drift
            penalty); the true archive keeps the raw results.
        evaluator: where true evaluations run: ``None`` calls
            ``task.evaluate`` on each batch; a :class:`udqd.DaskEvaluator`
            (or any object with ``evaluate(task, solutions) ->
            TaskResult``) runs each batch on its cluster.
        initial_bounds: ``(lower, upper)`` of the box the initial Sobol
            samples fill (default: the task's bounds; a smaller box where
            most of the bounds is invalid, e.g. ±40 for the path planner,
            whose genes have bounds ±200).
        validity: model where evaluations fail by a GP of validity (1 valid,
            0 failed) on every true evaluation, and keep out of both maps the
            solutions it puts below ½. ``"auto"`` (default): for tasks
            without a cheap validity check (not the airfoil, whose geometry
            is checked exactly).
        seed: seeds the Sobol sequences and the MAP-Elites runs.
    """

    def __init__(self, task, archive=None, *, initial_samples=50, samples_per_round=10, budget=1000, kappa=1.0,
                 generations=256, batch_size=128, mutation_rate=0.1, prediction_generations=None, train_every=2,
                 kernel="rbf", outputs=None, objective_transform=None, evaluator=None, initial_bounds=None, validity="auto",
                 seed=0):
        self.task = require_task(task)
        # The task's extras as it declares them (no probe: a probe would be a true evaluation).
        self.archive = archive if archive is not None else default_archive(task, extra_fields={}) \
            if task.extra_fields is not None else GridArchive(
                task.solution_dim, dims=task.settings.dims, ranges=task.measure_ranges, minimize=bool(task.minimize),
                qd_score_offset=task.settings.qd_score_offset)
        if not isinstance(self.archive, ArchiveBase):
            raise TypeError(f"archive must be a udqd archive (udqd.archives), got {type(self.archive).__name__}")
        if self.archive.solution_dim != task.solution_dim:
            raise ValueError(f"archive holds solutions of width {self.archive.solution_dim}, "
                             f"task has {task.solution_dim}")
        for name, v, lo in (("initial_samples", initial_samples, 2), ("samples_per_round", samples_per_round, 1),
                            ("budget", budget, 2), ("generations", generations, 0), ("batch_size", batch_size, 1),
                            ("train_every", train_every, 1)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise ValueError(f"{name} must be an integer of at least {lo}, got {v!r}")
        if initial_samples > budget:
            raise ValueError(f"initial_samples ({initial_samples}) must not exceed the budget ({budget})")
        if prediction_generations is None:
            prediction_generations = 2 * generations
        if isinstance(prediction_generations, bool) or not isinstance(prediction_generations, (int, np.integer)) \
                or prediction_generations < 0:
            raise ValueError(f"prediction_generations must be an integer >= 0, got {prediction_generations!r}")
        for name, v in (("kappa", kappa), ("mutation_rate", mutation_rate)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if kernel not in KERNELS:
            raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
        if evaluator is not None and not callable(getattr(evaluator, "evaluate", None)):
            raise TypeError("evaluator must have evaluate(task, solutions) -> TaskResult")
        self.initial_samples, self.samples_per_round, self.budget = int(initial_samples), int(samples_per_round), \
            int(budget)
        self.kappa, self.mutation_rate = float(kappa), float(mutation_rate)
        self.generations, self.batch_size = int(generations), int(batch_size)
        self.prediction_generations, self.train_every = int(prediction_generations), int(train_every)
        self.kernel = kernel
        self.outputs = outputs if outputs is not None else outputs_for(task)
        if not isinstance(self.outputs, Outputs):
            raise TypeError(f"outputs must be a udqd.sail.outputs.Outputs, got {type(self.outputs).__name__}")
        self.objective_transform = objective_transform
        #: Extras the objective transform adds to the maps (a design
        #: session's raw objective and penalty).
        self.map_fields: dict = {}
        #: Where the acquisition and prediction maps start (None: the
        #: observations; a design session's seeding sets its selection).
        self.seeds = None
        self.evaluator = evaluator
        self.seed = int(seed)
        if initial_bounds is None:
            initial_bounds = (task.lower_bounds, task.upper_bounds)
        try:
            lo, hi = (np.broadcast_to(np.asarray(b, dtype=np.float64), (task.solution_dim,)).copy()
                      for b in initial_bounds)
        except (TypeError, ValueError):
            raise ValueError(f"initial_bounds must be (lower, upper) of {task.solution_dim} genes") from None
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)
                and np.all(lo >= task.lower_bounds) and np.all(hi <= task.upper_bounds)):
            raise ValueError("initial_bounds must be finite, lower < upper, within the task's bounds")
        self.initial_bounds = (lo, hi)
        self.rng = np.random.default_rng(self.seed)
        #: Every valid true evaluation: solutions (N, n) and modelled outputs (N, K).
        self.observations = np.empty((0, task.solution_dim))
        self.targets = np.empty((0, len(self.outputs.names)))
        #: Solutions whose true evaluation failed (never chosen again).
        self.failures = np.empty((0, task.solution_dim))
        #: True evaluations spent (valid or not).
        self.evaluations = 0
        #: Rounds done (a round: fit, illuminate the acquisition, evaluate the chosen samples).
        self.rounds = 0
        self._sobol_drawn = 0
        self._init_drawn = 0
        self.gps = [GaussianProcess(task.lower_bounds, task.upper_bounds, kernel=kernel) for _ in self.outputs.names]
        self._fitted_on = -1
        self._fitted_failures = 0
        if validity not in ("auto", True, False):
            raise ValueError(f"validity must be 'auto', True or False, got {validity!r}")
        if validity == "auto":
            validity = not self.outputs.cheap_validity
        #: The GP of validity, for tasks without a cheap check (None: not modelled).
        self.validity_gp = GaussianProcess(task.lower_bounds, task.upper_bounds, kernel=kernel) if validity else None
        self.validity = bool(validity)
        self.acquisition_map: ArchiveBase | None = None
        self._prediction = None

    # -- true evaluations ------------------------------------------------------

    @property
    def remaining(self) -> int:
        """True evaluations left in the budget."""
        return self.budget - self.evaluations

    def _evaluate(self, x) -> TaskResult:
        """Evaluate ``x`` for real (never beyond the budget), keep the valid
        ones as observations and in the archive."""
        if len(x) > self.remaining:
            raise RuntimeError(f"{len(x)} evaluations asked with {self.remaining} left in the budget")
        res = self.task.evaluate(x) if self.evaluator is None else self.evaluator.evaluate(self.task, x)
        if len(res) != len(x):
            raise ValueError(f"the task returned {len(res)} results for {len(x)} solutions")
        self.evaluations += len(x)
        ok = np.asarray(res.valid, dtype=bool)
        if not ok.all():
            self.failures = np.vstack([self.failures, x[~ok]])
        if ok.any():
            sol, good = x[ok], res.subset(ok)
            t = np.asarray(self.outputs.targets(sol, good), dtype=np.float64).reshape(len(sol), -1)
            fine = np.all(np.isfinite(t), axis=1)
            self.observations = np.vstack([self.observations, sol[fine]])
            self.targets = np.vstack([self.targets, t[fine]])
            self.failures = np.vstack([self.failures, sol[~fine]])
            if fine.any():
                self.archive.add(sol[fine], good.objective[fine], good.measures[fine],
                                 **{k: v[fine] for k, v in good.extras.items() if k in self.archive.extra_fields})
        if self._bar is not None:
            self._bar.update(len(x))
        return res

    def _feasible(self, x) -> np.ndarray:
        ok = self.outputs.feasible(x)
        return np.ones(len(x), bool) if ok is None else np.asarray(ok, dtype=bool)

    def _initial_sampling(self):
        """SAIL's initial samples: Sobol points in the bounds until
        ``initial_samples`` are valid (cheaply refused points are skipped
        without an evaluation)."""
        from scipy.stats import qmc

        lo, hi = self.initial_bounds
        sobol = qmc.Sobol(self.task.solution_dim, scramble=True, seed=self.seed)
        if self._init_drawn:
            sobol.fast_forward(self._init_drawn)
        tries = 0
        while len(self.observations) < self.initial_samples and self.remaining > 0:
            need = min(self.initial_samples - len(self.observations), self.remaining)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # Sobol balance for n != 2^m
                x = lo + sobol.random(max(2 * need, 16)) * (hi - lo)
            self._init_drawn += len(x)
            x = x[self._feasible(x)][:need]
            tries += 1
            if tries > 10_000:
                raise RuntimeError(f"found only {len(self.observations)} valid initial samples")
            if len(x):
                self._evaluate(x)

    # -- the model -------------------------------------------------------------

    def fit(self, optimize: bool = True):
        """Fit every GP to the observations (``optimize=False``: keep the hyperparameters)."""
        if len(self.observations) < 2:
            raise RuntimeError(f"SAIL needs at least 2 valid observations to fit, has {len(self.observations)}")
        for i, gp in enumerate(self.gps):
            gp.fit(self.observations, self.targets[:, i], optimize=optimize)
        self._fit_validity(len(self.observations), len(self.failures), optimize)
        self._fitted_on = len(self.observations)
        self._fitted_failures = len(self.failures)
        self._prediction = None

    def _fit_validity(self, n_obs, n_fail, optimize):
        """The validity GP on the first ``n_obs`` observations (1) and
        ``n_fail`` failures (0); none while nothing has failed."""
        if self.validity_gp is None or n_fail == 0:
            return
        x = np.vstack([self.observations[:n_obs], self.failures[:n_fail]])
        y = np.concatenate([np.ones(n_obs), np.zeros(n_fail)])
        self.validity_gp.fit(x, y, optimize=optimize)

    def _ensure_fit(self):
        if (self._fitted_on, self._fitted_failures) != (len(self.observations), len(self.failures)):
            self.fit(optimize=self.rounds % self.train_every == 0 or self._fitted_on < 0)

    def surrogate(self, kappa=None) -> SurrogateTask:
        """The GPs as a task: the acquisition (``kappa``, default this run's) or, with 0, the mean."""
        self._ensure_fit()
        validity = self.validity_gp if self.validity_gp is not None and self.validity_gp.fitted and \
            self._fitted_failures > 0 else None
        return SurrogateTask(self.task, self.outputs, self.gps, self.kappa if kappa is None else kappa, validity)

    def _illuminate(self, kappa, generations, seed, progress=False) -> ArchiveBase:
        """MAP-Elites on the surrogate, started from the observations."""
        sur = self.surrogate(kappa)
        arch = self.archive.copy_empty(extra_fields=dict(sur.extra_fields, **self.map_fields))
        start = self.observations if self.seeds is None or not len(self.seeds) else self.seeds
        me = MapElites(sur, arch, batch_size=self.batch_size, mutation_rate=self.mutation_rate,
                       init=start, objective_transform=self.objective_transform, seed=seed)
        me.initialize()
        if len(arch) == 0:
            raise RuntimeError("no observation is valid under the surrogate: the map is empty")
        me.run(generations, progress=progress)
        return arch

    # -- a round ---------------------------------------------------------------

    def _choose(self, acq: ArchiveBase) -> np.ndarray:
        """Elites of the acquisition map at the bins of the next Sobol points
        over the measure space (empty bins, observed solutions and repeats
        skipped)."""
        from scipy.stats import qmc

        sobol = qmc.Sobol(acq.measure_dim, scramble=True, seed=self.seed + 1)
        if self._sobol_drawn:
            sobol.fast_forward(self._sobol_drawn)
        d = acq.data("dict")
        by_cell = dict(zip(d["index"].tolist(), range(len(d["index"]))))
        seen = {r.tobytes() for r in self.observations} | {r.tobytes() for r in self.failures}
        chosen, picked = [], set()
        for _ in range(_MAX_SOBOL_TRIES):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                u = sobol.random(self.samples_per_round)
            self._sobol_drawn += len(u)
            pts = acq.lower_bounds + u * (acq.upper_bounds - acq.lower_bounds)
            for cell in acq.index_of(pts).tolist():
                row = by_cell.get(cell)
                if row is None or cell in picked:
                    continue
                s = d["solution"][row]
                if s.tobytes() in seen:
                    continue
                picked.add(cell)
                chosen.append(s)
            if len(chosen) >= self.samples_per_round:
                break
        return np.asarray(chosen, dtype=np.float64).reshape(-1, self.task.solution_dim)

    def step(self):
        """One round: fit, illuminate the acquisition, evaluate the chosen
        samples (retrying, from the next Sobol points, for failed ones)."""
        if len(self.observations) < self.initial_samples and self.remaining > 0:
            self._initial_sampling()
            return
        if self.remaining <= 0:
            return
        self._ensure_fit()
        acq = self._illuminate(self.kappa, self.generations, int(self.rng.integers(2**63)))
        self.acquisition_map = acq
        want = min(self.samples_per_round, self.remaining)
        found, tries = 0, 0
        while found < want and self.remaining > 0 and tries < _MAX_SOBOL_TRIES:
            x = self._choose(acq)[: min(want - found, self.remaining)]
            tries += 1
            if not len(x):
                continue
            before = len(self.observations)
            self._evaluate(x)
            found += len(self.observations) - before
        if found < want:
            warnings.warn(f"SAIL round {self.rounds}: the acquisition map gave only {found} of {want} new valid "
                          "samples", RuntimeWarning, stacklevel=2)
        self.rounds += 1
        self._prediction = None

    _bar = None

    def run(self, progress=True, checkpoint=None, callback=None):
        """Run until the budget is spent. The progress bar counts true
        evaluations. With ``checkpoint`` (a path), the run is saved after
        every round; ``callback(sail)`` after each round may return False to
        stop. Returns the true archive."""
        if progress:
            from tqdm.auto import tqdm

            self._bar = tqdm(total=self.budget, initial=self.evaluations, desc="SAIL", unit="eval", leave=False)
        try:
            while self.remaining > 0:
                before = self.evaluations
                self.step()
                if self._bar is not None:
                    self._bar.set_postfix(observations=len(self.observations), elites=len(self.archive),
                                          refresh=False)
                if checkpoint is not None:
                    self.save(checkpoint)
                if callback is not None and callback(self) is False:
                    break
                if self.evaluations == before:
                    warnings.warn("SAIL found no new sample to evaluate; stopping before the budget is spent",
                                  RuntimeWarning, stacklevel=2)
                    break
        finally:
            if self._bar is not None:
                self._bar.close()
            self._bar = None
        return self.archive

    def prediction_map(self, generations=None, progress=False) -> ArchiveBase:
        """MAP-Elites on the GPs' mean (κ = 0), from the observations:
        SAIL's result, an archive of predicted objectives (cached until the
        model changes)."""
        g = self.prediction_generations if generations is None else int(generations)
        if self._prediction is not None and self._prediction[0] == (g, self._fitted_on) and \
                self._fitted_on == len(self.observations):
            return self._prediction[1]
        arch = self._illuminate(0.0, g, self.seed + 2, progress=progress)
        self._prediction = ((g, self._fitted_on), arch)
        return arch

    # -- checkpoints -----------------------------------------------------------

    def _config(self) -> dict:
        return dict(initial_samples=self.initial_samples, samples_per_round=self.samples_per_round,
                    budget=self.budget, kappa=self.kappa, generations=self.generations, batch_size=self.batch_size,
                    mutation_rate=self.mutation_rate, prediction_generations=self.prediction_generations,
                    train_every=self.train_every, kernel=self.kernel, seed=self.seed,
                    initial_bounds=[self.initial_bounds[0].tolist(), self.initial_bounds[1].tolist()],
                    validity=self.validity)

    def state(self) -> dict:
        """Plain arrays: the observations, the archive, the hyperparameters,
        the counters, the random and Sobol states, the settings."""
        st = {f"archive__{k}": v for k, v in self.archive.state().items()}
        theta = [gp.theta.tolist() if gp.theta is not None else None for gp in self.gps]
        st.update(format=np.array(_FORMAT), config=np.array(json.dumps(self._config())),
                  task_spec=np.array(json.dumps(task_spec(self.task))),
                  outputs=np.array(json.dumps({"names": list(self.outputs.names)})),
                  observations=self.observations, targets=self.targets, failures=self.failures,
                  theta=np.array(json.dumps({"theta": theta, "validity": None if self.validity_gp is None or
                                             self.validity_gp.theta is None else self.validity_gp.theta.tolist()})),
                  counters=np.array([self.evaluations, self.rounds, self._sobol_drawn, self._init_drawn,
                                     self._fitted_on, self._fitted_failures], dtype=np.int64),
                  rng_state=np.array(json.dumps(self.rng.bit_generator.state)))
        return st

    def save(self, path) -> Path:
        """Write a checkpoint ``.npz`` (no pickle), atomically."""
        return atomic_savez(path, **self.state())

    @classmethod
    def from_state(cls, state, task, *, objective_transform=None, evaluator=None, outputs=None) -> "Sail":
        """The run saved by :meth:`state` (checked; the task must be the one it was saved with)."""
        where = "Sail checkpoint"
        fmt = _checks.state_str(state, "format", where)
        if fmt != _FORMAT:
            raise StateError(f"not a udqd Sail checkpoint (format {fmt!r}, expected {_FORMAT!r})")
        check_task(_checks.state_json(state, "task_spec", where), task)
        config = _checks.state_json(state, "config", where)
        keys = {"initial_samples", "samples_per_round", "budget", "kappa", "generations", "batch_size",
                "mutation_rate", "prediction_generations", "train_every", "kernel", "seed", "initial_bounds", "validity"}
        if not isinstance(config, dict) or set(config) != keys:
            raise ValueError(f"{where}: config must have the keys {sorted(keys)}")
        archive = from_state({k[len("archive__"):]: state[k] for k in state if k.startswith("archive__")})
        try:
            s = cls(task, archive, objective_transform=objective_transform, evaluator=evaluator, outputs=outputs,
                    **config)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: config: {exc}") from None
        names = _checks.state_json(state, "outputs", where).get("names")
        if names != list(s.outputs.names):
            raise StateError(f"{where}: saved with the outputs {names}, this task models {list(s.outputs.names)}")
        obs = np.asarray(state.get("observations"))
        tg = np.asarray(state.get("targets"))
        if obs.dtype != np.float64 or obs.ndim != 2 or obs.shape[1] != task.solution_dim or \
                tg.dtype != np.float64 or tg.shape != (len(obs), len(names)) or \
                not (np.all(np.isfinite(obs)) and np.all(np.isfinite(tg))):
            raise ValueError(f"{where}: observations and targets must be finite float arrays of "
                             f"(n, {task.solution_dim}) and (n, {len(names)})")
        failures = np.asarray(state.get("failures"))
        counters = np.asarray(state.get("counters"))
        if failures.ndim < 1 or counters.dtype != np.int64 or counters.shape != (6,) or np.any(counters[:4] < 0) \
                or counters[4] < -1 or counters[0] > s.budget or counters[4] > len(obs) \
                or not 0 <= counters[5] <= len(failures):
            raise ValueError(f"{where}: counters must be 6 int64 values within the budget, and failures an array")
        thetas = _checks.state_json(state, "theta", where)
        theta = thetas.get("theta")
        vt = thetas.get("validity")
        if vt is not None:
            if s.validity_gp is None:
                raise StateError(f"{where}: a validity model is saved, the settings have none")
            vt = _theta(vt, f"{where}: the validity theta")
            if vt.ndim != 1 or not np.all(np.isfinite(vt)) or len(vt) != len(s.validity_gp._kernel().theta):
                raise ValueError(f"{where}: the validity theta has the wrong length or non-finite values")
            s.validity_gp.theta = vt
        if not isinstance(theta, list) or len(theta) != len(names):
            raise ValueError(f"{where}: theta must hold one entry per output")
        for gp, t in zip(s.gps, theta):
            if t is not None:
                t = _theta(t, f"{where}: theta")
                if t.ndim != 1 or not np.all(np.isfinite(t)) or len(t) != len(gp._kernel().theta):
                    raise ValueError(f"{where}: theta has the wrong length or non-finite values")
                gp.theta = t
        fails = np.asarray(state.get("failures"))
        if fails.dtype != np.float64 or fails.ndim != 2 or fails.shape[1] != task.solution_dim:
            raise ValueError(f"{where}: failures must be a float array of (N, {task.solution_dim})")
        s.observations, s.targets, s.failures = obs.copy(), tg.copy(), fails.copy()
        s.evaluations, s.rounds, s._sobol_drawn, s._init_drawn, fitted_on, fitted_failures = \
            (int(v) for v in counters)
        try:
            s.rng.bit_generator.state = _checks.state_json(state, "rng_state", where)
        except (TypeError, ValueError, KeyError) as exc:
            raise StateError(f"{where}: rng_state is not a valid generator state ({exc})") from None
        if fitted_on >= 2:
            # The GPs on the data they were last fitted to, hyperparameters as saved.
            for i, gp in enumerate(s.gps):
                gp.fit(obs[:fitted_on], tg[:fitted_on, i], optimize=False)
            if fitted_failures and s.validity_gp is not None and s.validity_gp.theta is not None:
                s._fit_validity(fitted_on, fitted_failures, optimize=False)
            s._fitted_on, s._fitted_failures = fitted_on, fitted_failures
        return s

    @classmethod
    def load(cls, path, task, **kwargs) -> "Sail":
        """Resume a run saved with :meth:`save` (``task``: the same task)."""
        state = load_npz(path, "Sail checkpoint")
        try:
            return cls.from_state(state, task, **kwargs)
        except ValueError as exc:
            raise StateError(f"{path}: {exc}") from None

    def __repr__(self) -> str:
        return (f"Sail(task={type(self.task).__name__}, evaluations={self.evaluations}/{self.budget}, "
                f"rounds={self.rounds}, observations={len(self.observations)})")


def _theta(value, what: str) -> np.ndarray:
    """A saved GP theta as floats; a ValueError naming ``what`` for anything else."""
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a list of numbers, got {type(value).__name__}") from None
