"""MAP-Elites (paper Alg. 1, docs/design.md §5): uniform parent selection over the
filled cells, Gaussian mutation clipped to the bounds, any udqd archive
(a 30 x 30 grid by default).

The loop is Python. For the tasks that live in Rust (path planning,
neurocontrol) a whole generation (parent sampling, mutation, evaluation,
redraws of invalid children, insertion) is one Rust call,
:class:`udqd._core.Generation`; for other tasks (``FunctionTask``, your own)
evaluation is the task's and insertion one Rust call per batch. Both paths
follow the same rules (below) and are reproducible from the seed, but they
use the random stream differently, so their runs differ.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

from . import _checks, _core
from ._io import StateError, atomic_savez, load_npz
from .archives import ArchiveBase, CVTArchive, GridArchive, from_state
from .tasks.base import DESCRIPTOR_FIELD, TaskResult, require_task
from .tasks.base import evaluate as evaluate_task
from .tasks.registry import FACTORY_KEY, saved_spec, task_spec
from .tasks.rust_task import core_describes, generation_core

_FORMAT = "udqd.MapElites/1"
#: Archives whose insertion the Rust generation knows (binning included).
_CORE_ARCHIVES = (GridArchive, CVTArchive)


def default_archive(task, dims=None, extra_fields=None) -> GridArchive:
    """A grid archive fitted to ``task``: its measure ranges and direction,
    ``dims`` (default: ``task.settings.dims``), and its extra fields
    (``task.extra_fields``, or found from one probe evaluation of the
    midpoint solution when that is None) plus ``extra_fields``."""
    task = require_task(task)
    fields = task.extra_fields
    if fields is None:
        mid = ((task.lower_bounds + task.upper_bounds) / 2)[None]
        res = task.evaluate(mid)
        fields = {k: (np.asarray(v).shape[1:], np.asarray(v).dtype) for k, v in res.extras.items()}
    fields = dict(fields)
    fields.update(extra_fields or {})
    return GridArchive(task.solution_dim, dims=task.settings.dims if dims is None else dims,
                       ranges=task.measure_ranges, minimize=bool(task.minimize), extra_fields=fields,
                       qd_score_offset=task.settings.qd_score_offset)


def check_task(saved: dict, task) -> None:
    """Raise when ``task`` is not the task a run was saved with (how it was
    made, the spec's ``factory``, does not count)."""
    now = json.loads(json.dumps(task_spec(task)))
    if not isinstance(saved, dict):
        raise StateError(f"the saved task spec must be a JSON object, got {saved!r}")
    saved = {k: v for k, v in saved_spec(saved, type(task)).items() if k != FACTORY_KEY}  # older files: fields they left out
    now.pop(FACTORY_KEY, None)
    if saved != now:
        diff = sorted(k for k in set(saved) | set(now) if saved.get(k) != now.get(k))
        raise StateError("the run was saved with another task: " + ", ".join(
            f"{k} {saved.get(k)!r} (saved) vs {now.get(k)!r}" for k in diff))


class MapElites:
    """MAP-Elites on a task.

    Args:
        task: a :class:`~udqd.tasks.Task`.
        archive: any udqd archive (:class:`~udqd.GridArchive`,
            :class:`~udqd.CVTArchive`; default: a grid of
            ``task.settings.dims`` over the task's measure ranges).
        batch_size: children per generation (all valid, see ``max_redraws``).
        mutation_rate: sigma of the Gaussian mutation as a fraction of each
            gene's range (upper - lower). Unset options (``batch_size``,
            ``mutation_rate``, ``init``, ``n_init``) come from
            ``task.settings``, the paper's settings for the maze tasks.
        init: ``"normal"`` (genes ~ N(0, init_sigma^2), clipped), ``"sobol"``
            (scrambled Sobol points in [-init_range, init_range]^n),
            ``"uniform"`` (genes uniform between the task's bounds, for tasks
            whose genes are not centred on 0) or an (N, n) array of initial
            solutions.
        n_init: valid initial solutions to collect (default 2000 for
            ``"normal"``, 200 for ``"sobol"``).
        max_redraws: how many rounds of redrawing invalid children (each round
            evaluates a batch sized from the valid rate seen so far) before the
            generation goes on with fewer children.
        objective_transform: optional ``fn(solutions, result) -> TaskResult``
            applied to the valid solutions just before they are inserted (the
            design session uses it for the drift penalty); rows it returns as
            invalid are not inserted (a gated decision's rejects).
        emitters: pyribs emitters (``ribs.emitters``: CMA-ME's and CMA-MAE's
            ``EvolutionStrategyEmitter``, ``GaussianEmitter``,
            ``IsoLineEmitter``, ...) that make each generation's children
            instead of udqd's Gaussian mutation, all built on one udqd
            archive. That archive may be ``archive`` itself (CMA-ME) or
            another (CMA-MAE's soft archive, ``learning_rate`` < 1), which
            then gets every batch too, while ``archive`` keeps the result.
            The children are clipped to the task's bounds; the objective
            transform (a session's drift penalty) is applied before the
            emitters' archive and rankers see the objective; invalid children
            are not inserted and rank last. Emitters see higher-is-better
            objectives (negated for a task that minimises; an archive's
            ``value`` is already positive for an improvement). With emitters
            the run starts from the emitters' own starting points, without
            initial samples, and a checkpoint holds the archive and counters
            but not the emitters' state (pass the emitters again on load).
        evaluator: where evaluations run, e.g. a :class:`udqd.DaskEvaluator`
            (a Dask cluster). :meth:`run` then illuminates in a steady state
            (a new child as each result returns, each result inserted as it
            arrives: ``batch_size`` results make a generation, and invalid
            children are not redrawn) and :meth:`step` sends its batches to
            it; the children in flight are kept in checkpoints. None: the
            task evaluates in this process.
        seed: seed of the random stream; same seed, same run.
    """

    def __init__(self, task, archive=None, *, batch_size=None, mutation_rate=None, init=None,
                 n_init=None, init_sigma=20.0, init_range=0.3, max_redraws=100,
                 objective_transform=None, seed=0, emitters=None, evaluator=None):
        self.task = require_task(task)
        self.archive = archive if archive is not None else default_archive(task)
        if not isinstance(self.archive, ArchiveBase):
            raise TypeError(f"archive must be a udqd archive (udqd.archives), got {type(self.archive).__name__}")
        if self.archive.solution_dim != task.solution_dim:
            raise ValueError(f"archive holds solutions of width {self.archive.solution_dim}, task has {task.solution_dim}")
        # Unset options take the task's own settings (the paper's for the maze tasks).
        defaults = task.settings.map_elites_options()
        batch_size = defaults["batch_size"] if batch_size is None else batch_size
        mutation_rate = defaults["mutation_rate"] if mutation_rate is None else mutation_rate
        init = defaults["init"] if init is None else init
        n_init = defaults["n_init"] if n_init is None else n_init
        if isinstance(batch_size, bool) or int(batch_size) != batch_size or int(batch_size) < 1:
            raise ValueError(f"batch_size must be an integer of at least 1, got {batch_size!r}")
        if not (float(mutation_rate) >= 0 and np.isfinite(mutation_rate)):
            raise ValueError("mutation_rate must be a finite number >= 0")
        if isinstance(init, str) and init not in ("normal", "sobol", "uniform"):
            raise ValueError(f"init must be 'normal', 'sobol', 'uniform' or an array, got {init!r}")
        self.batch_size = int(batch_size)
        self.mutation_rate = float(mutation_rate)
        self.init = init
        self.n_init = int(n_init)
        self.init_sigma = float(init_sigma)
        self.init_range = float(init_range)
        self.max_redraws = int(max_redraws)
        self.objective_transform = objective_transform
        #: Evaluate with the task's behaviour descriptors (the extra
        #: ``"descriptor"``); the design session sets it while a decision
        #: in behaviour space steers the search.
        self.descriptors = False
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.generation = 0
        self.evaluations = 0
        self._lo = np.asarray(task.lower_bounds, dtype=np.float64)
        self._hi = np.asarray(task.upper_bounds, dtype=np.float64)
        self._pending = None
        self._valid_rate = 1.0
        #: Run generations of Rust tasks in Rust (False: the Python loop,
        #: e.g. to compare the two in a benchmark).
        self._use_core = True
        self._core_task = generation_core(self.task)
        self._core_fields = self.task.extra_fields if self._core_task is not None else None
        self._generation_key = None
        self._generation_core = None
        self.emitters = self._check_emitters(emitters)
        if evaluator is not None and not (callable(getattr(evaluator, "evaluate", None))
                                          and callable(getattr(evaluator, "run", None))):
            raise TypeError("evaluator needs evaluate() and run() (a udqd.DaskEvaluator), "
                            f"got {type(evaluator).__name__}")
        self.evaluator = evaluator
        #: Children asked but not evaluated when a steady-state run stopped
        #: (one array per submission): the next run asks them first.
        self._in_flight = []

    def _check_emitters(self, emitters):
        """``emitters`` as a list, all on one udqd archive of this task's width."""
        if emitters is None:
            return None
        emitters = list(emitters)
        if not emitters:
            raise ValueError("emitters must hold at least one emitter (or be None for udqd's mutation)")
        for e in emitters:
            if not (callable(getattr(e, "ask", None)) and callable(getattr(e, "tell", None))):
                raise TypeError(f"an emitter needs ask() and tell() (a ribs.emitters emitter), got {type(e).__name__}")
        archives = {id(getattr(e, "archive", None)) for e in emitters}
        arch = getattr(emitters[0], "archive", None)
        if len(archives) != 1 or not isinstance(arch, ArchiveBase):
            raise ValueError("all emitters must be built on one udqd archive (udqd.GridArchive, udqd.CVTArchive "
                             "or udqd.pyribs's)")
        if arch.solution_dim != self.task.solution_dim:
            raise ValueError(f"the emitters' archive holds solutions of width {arch.solution_dim}, "
                             f"the task has {self.task.solution_dim}")
        if arch.minimize != self.archive.minimize:
            raise ValueError("the emitters' archive and the archive must both minimise or both maximise")
        return emitters

    # -- evaluation ------------------------------------------------------------

    def evaluate(self, solutions) -> TaskResult:
        """Evaluate a batch with the task, or the evaluator (counted in ``evaluations``)."""
        if self.evaluator is not None:
            res = self.evaluator.evaluate(self.task, solutions, descriptors=self.descriptors)
        else:
            res = evaluate_task(self.task, solutions, descriptors=self.descriptors)
        self.evaluations += len(res)
        return res

    def _insert(self, solutions, res: TaskResult):
        ok = res.valid
        if not ok.all():
            solutions, res = solutions[ok], res.subset(ok)
        if self.objective_transform is not None:
            res = self.objective_transform(solutions, res)
            ok = res.valid  # the transform may keep some out (a gated decision)
            if not ok.all():
                solutions, res = solutions[ok], res.subset(ok)
        return self.archive.add(solutions, res.objective, res.measures, **res.extras)

    # -- initialisation --------------------------------------------------------

    def _draw_init(self, n, sobol):
        if isinstance(self.init, str) and self.init == "sobol":
            r = self.init_range
            return np.clip(sobol.random(n) * 2 * r - r, self._lo, self._hi)
        if isinstance(self.init, str) and self.init == "uniform":
            return self.rng.uniform(self._lo, self._hi, (n, self.task.solution_dim))
        return np.clip(self.rng.normal(0.0, self.init_sigma, (n, self.task.solution_dim)), self._lo, self._hi)

    def initialize(self):
        """Fill the archive with the initial samples (done by the first
        :meth:`ask` when the archive is empty)."""
        if not isinstance(self.init, str):
            x = np.asarray(self.init, dtype=np.float64)
            res = self.evaluate(x)
            self._insert(x, res)
            return
        sobol = None
        if self.init == "sobol":
            from scipy.stats import qmc

            sobol = qmc.Sobol(self.task.solution_dim, scramble=True, seed=self.rng)
        found, attempts = 0, 0
        while found < self.n_init:
            need = self.n_init - found
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # Sobol balance warning for n != 2^m
                x = self._draw_init(need if sobol is not None else max(need, 2 * self.batch_size), sobol)
            res = self.evaluate(x)
            ok = np.flatnonzero(res.valid)[:need]
            self._insert(x[ok], res.subset(ok))
            found += len(ok)
            attempts += len(x)
            if attempts > 1000 * self.n_init:
                raise RuntimeError(f"found only {found} valid initial solutions in {attempts} draws")

    # -- ask / tell ------------------------------------------------------------

    def _seed(self) -> int:
        """A 64-bit seed for a Rust stream, the next raw draw of this run's
        generator (``rng.integers(0, 2**63)`` costs up to 30 µs; a raw draw
        under 1 µs)."""
        return int(self.rng.bit_generator.random_raw())

    def _mutants(self, n):
        parents = self.archive.sample_solutions(n, self.rng)
        # The normal draws run in Rust, seeded from this run's generator.
        seed = self._seed()
        sigma = self.mutation_rate * (self._hi - self._lo)
        return _core.mutate(parents, sigma, self._lo, self._hi, seed)

    def ask(self) -> np.ndarray:
        """A generation of children: mutated copies of uniformly drawn elites."""
        if len(self.archive) == 0:
            self.initialize()
            if len(self.archive) == 0:
                raise RuntimeError("the archive is still empty after initialisation")
        self._pending = self._mutants(self.batch_size)
        return self._pending

    def tell(self, result: TaskResult, solutions=None):
        """Insert the evaluated children of the last :meth:`ask` (or
        ``solutions``): ``result`` is the task's own result (``task.evaluate``);
        invalid rows are dropped and the objective transform applied here.
        Counts the generation; returns the add result."""
        x = self._pending if solutions is None else np.asarray(solutions, dtype=np.float64)
        if x is None:
            raise RuntimeError("tell() without ask(): pass the solutions")
        if len(x) != len(result):
            raise ValueError(f"{len(result)} results for {len(x)} solutions")
        out = self._insert(x, result)
        self._pending = None
        self.generation += 1
        return out

    def step(self):
        """One generation: ask, evaluate, redraw invalid children, tell.

        Returns the add result of the valid children
        (``{"status", "index"}``)."""
        if self.emitters is not None:
            return self._emitter_step()
        # While descriptors are asked for (a behaviour-space decision
        # steers), the Rust generation evaluates with them when they are the
        # core's; otherwise the Python loop does.
        if self._use_core and self._core_task is not None and self.evaluator is None and \
                (not self.descriptors or core_describes(self.task)):
            return self._core_step()
        return self._python_step()

    def _generation(self):
        """The Rust generation for the current settings (built again when
        ``batch_size``, ``mutation_rate``, ``max_redraws`` or ``descriptors``
        were changed)."""
        points = self.task.descriptor_points if self.descriptors else 0
        key = (self.batch_size, self.mutation_rate, self.max_redraws, points)
        if key != self._generation_key:
            sigma = self.mutation_rate * (self._hi - self._lo)
            self._generation_core = _core.Generation(self._core_task, self.batch_size, self.max_redraws, sigma,
                                                     self._lo, self._hi, descriptor_points=points)
            self._generation_key = key
        return self._generation_core

    def _core_step(self):
        """:meth:`step` in one Rust call. With an objective transform, the
        valid children come back to Python once, to be transformed and
        inserted here."""
        arch = self.archive
        if len(arch) == 0:
            self.initialize()
            if len(arch) == 0:
                raise RuntimeError("the archive is still empty after initialisation")
        # Rust inserts when the archive stores exactly what it reports (the
        # task's extras); otherwise (a transform, other extras) Python does.
        insert = self.objective_transform is None and type(arch) in _CORE_ARCHIVES and \
            arch.takes_store_batches(self._core_fields)
        seed = self._seed()
        self._pending = None  # as ask() would: a tell() now has no batch of its own

        def fill(store):
            step = self._generation().step(store, seed, self._valid_rate, insert)
            return ((step.index, step.kept, step.extras) if insert else None), step

        step = arch.add_with(fill)
        self.evaluations += step.evaluated
        self._valid_rate = step.valid_rate
        if insert:
            out = {"status": step.status, "index": step.index}
        if not insert:
            extras = dict(step.extras)
            if step.descriptors is not None:
                extras[DESCRIPTOR_FIELD] = step.descriptors
            res = TaskResult(step.objective, step.measures, np.ones(len(step.objective), dtype=bool), extras)
            out = self._insert(step.solutions, res)
        self.generation += 1
        return out

    def _emitter_step(self):
        """:meth:`step` with pyribs emitters: ask each, evaluate all children
        at once, insert the valid ones (transformed) into the emitters'
        archive and the result archive, tell each emitter its rows."""
        asked = [np.asarray(e.ask(), dtype=np.float64) for e in self.emitters]
        sizes = [len(a) for a in asked]
        x = np.clip(np.concatenate(asked).reshape(-1, self.task.solution_dim), self._lo, self._hi)
        res = self.evaluate(x)
        ok = np.asarray(res.valid, dtype=bool).copy()
        sol, good = x[ok], res.subset(ok)
        if self.objective_transform is not None and len(sol):
            good = self.objective_transform(sol, good)
            keep = np.asarray(good.valid, dtype=bool)
            if not keep.all():  # a gated decision's rejects count as invalid
                rows = np.flatnonzero(ok)
                ok[rows[~keep]] = False
                sol, good = sol[keep], good.subset(keep)
        n = len(x)
        soft = self.emitters[0].archive
        objective = np.zeros(n)
        measures = np.zeros((n, soft.measure_dim))
        status = np.zeros(n, dtype=np.int32)
        value = np.zeros(n)
        out = {"status": np.zeros(0, dtype=np.int32), "index": np.zeros(0, dtype=np.int64)}
        if len(sol):
            if soft is not self.archive:
                fields = soft.extra_fields
                info = soft.add(sol, good.objective, good.measures,
                                **{k: v for k, v in good.extras.items() if k in fields})
                out = self.archive.add(sol, good.objective, good.measures, **good.extras)
            else:
                info = out = soft.add(sol, good.objective, good.measures, **good.extras)
            objective[ok] = good.objective
            measures[ok] = good.measures
            status[ok] = info["status"]
            value[ok] = info["value"]
        # Emitters rank higher as better; invalid children rank last.
        if self.archive.minimize:
            objective = -objective
        if ok.any() and not ok.all():
            objective[~ok] = objective[ok].min() - 1.0
            value[~ok] = value[ok].min() - 1.0
            measures[~ok] = np.clip(measures[ok][0], soft.lower_bounds, soft.upper_bounds)
        elif not ok.any():
            value[:] = -1.0
            measures[:] = soft.lower_bounds
        start = 0
        for e, k in zip(self.emitters, sizes):
            rows = slice(start, start + k)
            e.tell(x[rows], objective[rows], measures[rows], {"status": status[rows], "value": value[rows]})
            start += k
        self.generation += 1
        return out

    def _python_step(self):
        x = self.ask()
        res = self.evaluate(x)
        redraws = 0
        while not res.valid.all() and redraws < self.max_redraws:
            bad = np.flatnonzero(~res.valid)
            # Draw enough candidates for the missing slots in one batch (from
            # the valid fraction seen so far): one Rust call instead of many.
            rate = max(self._valid_rate, 0.01)
            m = int(min(4096, np.ceil(1.1 * len(bad) / rate)))
            cand = self._mutants(m)
            sub = self.evaluate(cand)
            self._valid_rate = 0.9 * self._valid_rate + 0.1 * float(sub.valid.mean())
            ok = np.flatnonzero(sub.valid)[: len(bad)]
            fill = bad[: len(ok)]
            x = x.copy()
            x[fill] = cand[ok]
            res = _replace_rows(res, fill, sub.subset(ok))
            redraws += 1
        return self.tell(res, x)

    def run(self, generations: int, callback=None, progress=True, checkpoint=None, checkpoint_every=1000):
        """Run ``generations`` generations.

        ``callback(map_elites)`` is called after each generation (return
        ``False`` to stop early). With ``checkpoint`` (a path), the run is
        saved every ``checkpoint_every`` generations and at the end.
        Shows a tqdm bar with coverage and the best objective. With an
        evaluator (and no emitters) the run is its steady state
        (:meth:`udqd.DaskEvaluator.run`).
        """
        if self.evaluator is not None and self.emitters is None:
            return self.evaluator.run(self, generations, callback=callback, progress=progress,
                                      checkpoint=checkpoint, checkpoint_every=checkpoint_every)
        generations = int(generations)
        if generations < 0:
            raise ValueError("generations must be >= 0")
        if int(checkpoint_every) < 1:
            raise ValueError("checkpoint_every must be at least 1")
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=generations, desc="MAP-Elites", unit="gen", leave=False, mininterval=0.25)
        try:
            for g in range(generations):
                self.step()
                if bar is not None:
                    bar.update(1)
                    if g % 64 == 0 or g == generations - 1:
                        st = self.archive.stats
                        best = st.obj_min if self.archive.minimize else st.obj_max
                        bar.set_postfix(coverage=f"{st.coverage:.1%}", best=f"{best:.4g}", refresh=False)
                if checkpoint is not None and (g + 1) % int(checkpoint_every) == 0:
                    self.save(checkpoint)
                if callback is not None and callback(self) is False:
                    break
        finally:
            if bar is not None:
                bar.close()
        if checkpoint is not None:
            self.save(checkpoint)
        return self.archive

    # -- checkpoints -----------------------------------------------------------

    def state(self) -> dict:
        """Plain arrays: the archive, the RNG state, counters and settings."""
        st = {f"archive__{k}": v for k, v in self.archive.state().items()}
        config = dict(batch_size=self.batch_size, mutation_rate=self.mutation_rate,
                      init=self.init if isinstance(self.init, str) else "array", n_init=self.n_init,
                      init_sigma=self.init_sigma, init_range=self.init_range,
                      max_redraws=self.max_redraws, seed=self.seed)
        st.update(
            format=np.array(_FORMAT),
            config=np.array(json.dumps(config)),
            rng_state=np.array(json.dumps(self.rng.bit_generator.state)),
            task_spec=np.array(json.dumps(task_spec(self.task))),
            generation=np.array(self.generation, dtype=np.int64),
            valid_rate=np.array(self._valid_rate, dtype=np.float64),
            evaluations=np.array(self.evaluations, dtype=np.int64),
        )
        if self._in_flight:  # children a steady-state run asked but did not get back
            st["in_flight"] = np.concatenate(self._in_flight).astype(np.float64)
            st["in_flight_sizes"] = np.array([len(x) for x in self._in_flight], dtype=np.int64)
        return st

    def save(self, path) -> Path:
        """Write a checkpoint ``.npz`` (no pickle), atomically."""
        return atomic_savez(path, **self.state())

    @classmethod
    def from_state(cls, state, task, objective_transform=None, emitters=None, evaluator=None) -> "MapElites":
        """The run saved by :meth:`state`. Every field is checked (kind,
        shape, range) and the task must be the one the run was saved with;
        any problem is a ``ValueError`` that names the field."""
        where = "MapElites checkpoint"
        fmt = _checks.state_str(state, "format", where)
        if fmt != _FORMAT:
            raise StateError(f"not a udqd MapElites checkpoint (format {fmt!r}, expected {_FORMAT!r})")
        check_task(_checks.state_json(state, "task_spec", where), task)
        config = _checks.state_json(state, "config", where)
        keys = {"batch_size", "mutation_rate", "init", "n_init", "init_sigma", "init_range", "max_redraws", "seed"}
        if set(config) != keys:
            raise ValueError(f"{where}: config must have the keys {sorted(keys)}, got {sorted(config)}")
        for k in ("batch_size", "n_init"):
            _checks.json_number(config, k, f"{where} config", integer_only=True, minimum=1)
        _checks.json_number(config, "max_redraws", f"{where} config", integer_only=True, minimum=0)
        _checks.json_number(config, "seed", f"{where} config", integer_only=True)
        for k in ("mutation_rate", "init_sigma", "init_range"):
            _checks.json_number(config, k, f"{where} config", minimum=0)
        if config["init"] not in ("normal", "sobol", "uniform", "array"):
            raise ValueError(f"{where}: config init must be 'normal', 'sobol', 'uniform' or 'array', "
                             f"got {config['init']!r}")
        if config["init"] == "array":
            config["init"] = "normal"
        generation = _checks.state_int(state, "generation", where, minimum=0)
        evaluations = _checks.state_int(state, "evaluations", where, minimum=0)
        valid_rate = _checks.state_float(state, "valid_rate", where, minimum=0.0, maximum=1.0)
        rng_state = _checks.state_json(state, "rng_state", where)
        archive = from_state({k[len("archive__"):]: state[k] for k in state if k.startswith("archive__")})
        minimize = getattr(task, "minimize", None)
        if minimize is not None and bool(minimize) != archive.minimize:
            raise ValueError(f"{where}: the archive has minimize={archive.minimize}, the task minimize={bool(minimize)}")
        me = cls(task, archive, objective_transform=objective_transform, emitters=emitters, evaluator=evaluator,
                 **config)
        try:
            me.rng.bit_generator.state = rng_state
        except (TypeError, ValueError, KeyError) as exc:
            raise StateError(f"{where}: rng_state is not a {type(me.rng.bit_generator).__name__} state ({exc})") from None
        me.generation = generation
        me.evaluations = evaluations
        me._valid_rate = valid_rate
        me._in_flight = _saved_in_flight(state, task.solution_dim, where)
        return me

    @classmethod
    def load(cls, path, task, objective_transform=None, emitters=None, evaluator=None) -> "MapElites":
        """Resume a run saved with :meth:`save`; ``task`` must be the same task.

        Raises ``FileNotFoundError`` for a missing file and
        :class:`udqd.StateError` (a ``ValueError``)
        (naming the file and the problem) for a damaged, edited or foreign
        one."""
        state = load_npz(path, "MapElites checkpoint")
        try:
            return cls.from_state(state, task, objective_transform, emitters, evaluator)
        except ValueError as exc:
            raise StateError(f"{path}: {exc}") from None

    def __repr__(self) -> str:
        return (f"MapElites(task={type(self.task).__name__}, generation={self.generation}, "
                f"elites={len(self.archive)}/{self.archive.cells})")


def _saved_in_flight(state, width, where) -> list:
    """The children in flight a checkpoint holds (one array per
    submission), checked; [] when it holds none."""
    if "in_flight" not in state and "in_flight_sizes" not in state:
        return []
    try:
        x = np.asarray(state["in_flight"])
        sizes = np.asarray(state["in_flight_sizes"])
    except KeyError as exc:
        raise ValueError(f"{where}: in_flight and in_flight_sizes come together ({exc} is missing)") from None
    if x.dtype != np.float64 or x.ndim != 2 or x.shape[1] != width or not np.isfinite(x).all():
        raise ValueError(f"{where}: in_flight must be a finite float64 (N, {width}) array")
    if sizes.dtype.kind != "i" or sizes.ndim != 1 or (sizes < 1).any() or sizes.sum() != len(x):
        raise ValueError(f"{where}: in_flight_sizes must be positive integers that add up to {len(x)}")
    return np.split(x, np.cumsum(sizes)[:-1])


def _replace_rows(res: TaskResult, rows, sub: TaskResult) -> TaskResult:
    out = TaskResult(res.objective.copy(), res.measures.copy(), res.valid.copy(),
                     {k: v.copy() for k, v in res.extras.items()})
    out.objective[rows] = sub.objective
    out.measures[rows] = sub.measures
    out.valid[rows] = sub.valid
    for k in out.extras:
        out.extras[k][rows] = sub.extras[k]
    return out
