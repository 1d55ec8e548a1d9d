"""One run of the paper's protocol and the work it is made of.

A *run* is one variant's continuation after a simulated user's selection
(paper §4): replicate r's first MAP-Elites iteration, the user selects the
elites leaving ring 1 through ``exit``, the model (t-SNE + GPs) is fit, and
MAP-Elites continues for ``generations_after`` generations under
``variant`` with the given mutation rate and penalty weight. Everything that
defines a run is a field of :class:`RunSpec`, and its :attr:`RunSpec.key`
hashes them all, so results of different settings never mix.

The work splits into four functions the runner submits as tasks:
:func:`first_iteration` (one per task, replicate, budget, seed: shared by
every exit, variant, mutation rate and weight), :func:`fit_selection` (one
per first iteration and exit: shared by every variant, mutation rate and
weight), :func:`continue_exit_free` (the baseline's continuation, which
no selection steers: shared by the exits) and :func:`continue_run` (one
per run). They pass plain arrays, so
they travel between Dask workers without pickling Rust objects.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from .. import __version__
from .. import variants
from . import blas

#: ``exit_rule`` values: the crossing rule of docs/design.md §2 only, or also
#: the authors' first-goal rule (``evalFirstGoal.m``) as a second metric.
EXIT_RULES = ("crossing", "crossing+first-goal")


#: The paper's two tasks, the ones its protocols are defined for.
PAPER_TASKS = ("planning", "control")
#: The tasks the protocols run on: the paper's, and the airfoil design case
#: its authors transfer the results to (its user selects by nose shape:
#: :mod:`udqd.experiments.selections`).
TASKS = PAPER_TASKS + ("airfoil",)


def check_task(name: str) -> str:
    if name not in TASKS:
        raise ValueError(f"the experiments cover the tasks {TASKS}, got {name!r}")
    return name


def paper_settings(name: str):
    """The task's paper settings (a :class:`~udqd.tasks.base.TaskSettings`)."""
    from ..tasks import registry

    return registry.settings(check_task(name))


def _task(name: str, replicate: int, descriptor: str = "arc"):
    """The task of a replicate: robot replicates start at 30°, 90°, …, 330°
    (paper §4.1); planning replicates differ by seed only. ``descriptor``:
    the behaviour descriptor's kind (:data:`udqd.tasks.maze_task.DESCRIPTORS`)."""
    from ..tasks import registry

    if name == "control":
        return registry.make(name, heading_deg=30.0 + 60.0 * replicate, descriptor=descriptor)
    if name == "airfoil":  # replicates differ by seed; one descriptor (the outline)
        return registry.make(name)
    return registry.make(check_task(name), descriptor=descriptor)


@dataclass(frozen=True)
class RunSpec:
    """Every setting that defines one run (and so its row's key)."""

    task: str
    replicate: int
    exit: int
    variant: str
    generations: int
    generations_after: int
    mutation_rate: float
    penalty_weight: float
    seed: int = 0
    exit_rule: str = "crossing"
    version: str = field(default=__version__)
    #: What the selection model is fit on: "genome" (the paper) or "behaviour".
    space: str = "genome"
    #: The behaviour descriptor's kind (:data:`udqd.tasks.maze_task.DESCRIPTORS`);
    #: only behaviour-space runs use one.
    descriptor: str = "arc"
    #: Children per generation in both iterations; ``None``: the paper's
    #: (the task's ``batch_size``, 32). The authors' code makes 30.
    children: int | None = None

    def __post_init__(self):
        check_task(self.task)
        from ..tasks.maze_task import DESCRIPTORS
        from ..udhm import SPACES

        if self.space not in SPACES:
            raise ValueError(f"space must be one of {SPACES}, got {self.space!r}")
        if self.descriptor not in DESCRIPTORS:
            raise ValueError(f"descriptor must be one of {DESCRIPTORS}, got {self.descriptor!r}")
        if self.descriptor != "arc" and self.space != "behaviour":
            # A genome-space run does not use it: one run, one key.
            raise ValueError(f"descriptor {self.descriptor!r} is for behaviour-space runs (space='behaviour')")
        variants.get(self.variant)  # ValueError names the known variants
        if self.exit_rule not in EXIT_RULES:
            raise ValueError(f"exit_rule must be one of {EXIT_RULES}, got {self.exit_rule!r}")
        for name in ("replicate", "generations", "generations_after"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if int(self.exit) < 1:
            raise ValueError(f"exit must be 1 or more, got {self.exit!r}")
        if not (np.isfinite(self.mutation_rate) and self.mutation_rate >= 0):
            raise ValueError(f"mutation_rate must be a finite number >= 0, got {self.mutation_rate!r}")
        if not (np.isfinite(self.penalty_weight) and self.penalty_weight >= 0):
            raise ValueError(f"penalty_weight must be a finite number >= 0, got {self.penalty_weight!r}")
        if self.children is not None:
            if isinstance(self.children, bool) or int(self.children) != self.children or int(self.children) < 1:
                raise ValueError(f"children must be an integer of at least 1, got {self.children!r}")
            # The paper's number is the default: one run, one key.
            paper = paper_settings(self.task).batch_size
            object.__setattr__(self, "children", None if int(self.children) == paper else int(self.children))
        # Normalise types so equal settings give equal keys (1 == 1.0 == np.int64(1)).
        for name in ("replicate", "exit", "generations", "generations_after", "seed"):
            object.__setattr__(self, name, int(getattr(self, name)))
        for name in ("mutation_rate", "penalty_weight"):
            object.__setattr__(self, name, float(getattr(self, name)))

    def settings(self) -> dict:
        d = asdict(self)
        if d["space"] == "genome":  # the paper's runs keep the keys they had before behaviour space
            del d["space"]
        if d["descriptor"] == "arc":  # likewise before the descriptor could be chosen
            del d["descriptor"]
        if d["children"] is None:  # and before the children per generation could be
            del d["children"]
        return d

    @property
    def key(self) -> str:
        """Hash of all settings: the run's identity in the results store."""
        return _hash(self.settings())

    @property
    def row_keys(self) -> tuple:
        """The keys of the rows the run gives: its own."""
        return (self.key,)

    @property
    def first_key(self) -> str:
        """Identity of the first iteration this run continues."""
        d = dict(task=self.task, replicate=self.replicate, generations=self.generations, seed=self.seed,
                 version=self.version)
        if self.descriptor != "arc":  # the state records its task, descriptor included
            d["descriptor"] = self.descriptor
        if self.children is not None:
            d["children"] = self.children
        return _hash(d)

    @property
    def batch_size(self) -> int:
        """Children per generation the run's iterations make."""
        return paper_settings(self.task).batch_size if self.children is None else self.children

    @property
    def exit_free(self) -> bool:
        """Whether the continuation ignores the selection: a variant that
        neither penalises nor seeds (the baseline ``"none"``) continues the
        first iteration the same way whatever exit the user picked, so the
        runner runs it once (:attr:`continuation_key`) and scores it per exit."""
        v = variants.get(self.variant)
        return not (v.penalizes or v.seeds)

    @property
    def continuation_key(self) -> str:
        """Identity of the continued archive: for an :attr:`exit_free` run,
        its settings without the exit and the exit rule (they only score
        it); the run key otherwise."""
        if not self.exit_free:
            return self.key
        d = self.settings()
        del d["exit"], d["exit_rule"]
        return _hash(dict(d, continuation="exit-free"))

    @property
    def projection_key(self) -> str:
        """Identity of the similarity map and T̂ the run's model is made of:
        the first iteration and the space (no selection enters them), so
        the exits of a replicate share them."""
        return _hash(dict(first=self.first_key, space=self.space, projection=True))

    @property
    def model_key(self) -> str:
        """Identity of the fitted selection model this run uses."""
        if self.space == "genome":
            return _hash(dict(first=self.first_key, exit=self.exit))
        return _hash(dict(first=self.first_key, exit=self.exit, space=self.space))


def _hash(d: dict) -> str:
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:20]


# -- the work --------------------------------------------------------------


def first_iteration(task: str, replicate: int, generations: int, seed: int, descriptor: str = "arc",
                    children: int | None = None) -> dict:
    """The first MAP-Elites iteration at the task's paper settings
    (``children`` per generation: ``None`` for the paper's); returns the
    MapElites state (plain arrays), which the continuations resume with the
    same children per generation. It does not use the descriptor, but its
    state records the task it was run with."""
    from ..map_elites import MapElites

    t = _task(task, replicate, descriptor)
    me = MapElites(t, seed=seed + replicate, batch_size=children)
    me.run(generations, progress=False)
    return me.state()


def fit_projection(task: str, replicate: int, state: dict, space: str = "genome", descriptor: str = "arc") -> dict:
    """The similarity map (t-SNE) of the first iteration's archive and T̂
    fit on it (on the genomes or the behaviour descriptors by ``space``),
    as plain arrays with the seconds it took; no selection enters it, so
    :func:`fit_selection` of every exit can share it."""
    from ..map_elites import MapElites
    from ..session import DesignSession

    t = _task(task, replicate, descriptor)
    base = DesignSession.from_map_elites(MapElites.from_state(state, t))
    t0 = time.perf_counter()
    out = base.projection_model(space).to_arrays()
    out["projection_seconds"] = np.array(time.perf_counter() - t0)
    out["blas"] = np.array(blas.kernels())
    return out


def fit_selection(task: str, replicate: int, state: dict, exit: int, space: str = "genome",
                  descriptor: str = "arc", projection: dict | None = None, sharers: int = 1) -> dict | None:
    """The simulated user selects ring-1 ``exit``; fits the model (t-SNE +
    GPs, on the genomes or the behaviour descriptors by ``space``) once,
    or takes ``projection`` (:func:`fit_projection` of the same archive and
    space), which ``sharers`` selections share: its seconds are counted
    in each one's ``fit_seconds`` by that share. Returns the decision as
    plain arrays, or ``None`` when the selection is empty or everything
    (nothing to model)."""
    from ..map_elites import MapElites
    from ..session import DesignSession
    from ..udhm import ProjectionModel
    from .selections import selector

    t = _task(task, replicate, descriptor)
    base = DesignSession.from_map_elites(MapElites.from_state(state, t))
    user = selector(task, exit)
    mask = user(base.archive)
    if not mask.any() or mask.all():
        return {"empty": np.array(True), "elites": np.array(len(mask)), "selected": np.array(int(mask.sum())),
                "blas": np.array(blas.kernels())}
    t0 = time.perf_counter()
    model = None
    if projection is not None:
        model = ProjectionModel.from_arrays(projection)
        t0 -= float(projection["projection_seconds"]) / max(int(sharers), 1)
    out = base.select(mask, variant="none", space=space, model=model).to_arrays()
    out["fit_seconds"] = np.array(time.perf_counter() - t0)
    out["blas"] = np.array(blas.join([blas.kernels(), (projection or {}).get("blas")]))
    if getattr(user, "threshold", None) is not None:  # a rule fixed at selection time
        out["rule_threshold"] = np.array(user.threshold)
    return out


def _resume(spec: RunSpec, state: dict, task):
    """A design session on the MapElites run saved in ``state``, at the
    spec's mutation rate and weight."""
    from ..map_elites import MapElites
    from ..session import DesignSession

    me = MapElites.from_state(state, task)
    me.mutation_rate = spec.mutation_rate
    return DesignSession.from_map_elites(me, penalty_weight=spec.penalty_weight)


def continue_exit_free(spec: RunSpec, state: dict) -> dict:
    """The continuation of an :attr:`~RunSpec.exit_free` run (the baseline):
    MapElites for ``generations_after`` generations at the spec's mutation
    rate, no decision steering it. Returns the MapElites state (plain
    arrays), which :func:`continue_run` scores for each exit."""
    if not spec.exit_free:
        raise ValueError(f"variant {spec.variant!r} steers the search: its continuation depends on the exit")
    t0 = time.perf_counter()
    s = _resume(spec, state, _task(spec.task, spec.replicate, spec.descriptor))
    s.illuminate(spec.generations_after, progress=False)
    out = s.map_elites.state()
    out["continuation_seconds"] = np.array(time.perf_counter() - t0)
    out["blas"] = np.array(blas.kernels())
    return out


def continue_run(spec: RunSpec, state: dict, fitted: dict, continued: dict | None = None, sharers: int = 1) -> dict:
    """One run: continue the first iteration under the spec's variant,
    mutation rate and weight; returns its row (settings, key, metrics,
    seconds, and the BLAS kernels its model was computed with: :mod:`.blas`).
    ``continued``: for an :attr:`~RunSpec.exit_free` run, the
    continuation :func:`continue_exit_free` made, which is then only scored;
    ``sharers`` runs score it, and the row's ``seconds`` includes its share
    of the continuation's time."""
    from ..metrics import selection_metrics
    from ..udhm import Decision
    from .exit_rules import first_goal_metrics
    from .selections import selector

    if continued is not None and not spec.exit_free:
        raise ValueError(f"variant {spec.variant!r} steers the search: it cannot be scored on a shared continuation")
    want = spec.batch_size
    got = json.loads(str(state["config"]))["batch_size"]
    if got != want:  # the continuation resumes the first iteration's children per generation
        raise ValueError(f"the first iteration made {got} children per generation, the run's settings say {want}")
    t0 = time.perf_counter()
    row = dict(spec.settings(), space=spec.space, descriptor=spec.descriptor, run_key=spec.key)
    if "empty" in fitted:  # nothing (or everything) to select: record, do not run
        row.update(correct=np.nan, incorrect=np.nan, drift=np.nan, elites=int(fitted["elites"]),
                   selected=int(fitted["selected"]), objective=np.nan)
    else:
        t = _task(spec.task, spec.replicate, spec.descriptor)
        fit = Decision.from_arrays(fitted)
        dec = Decision(model=fit.model, coords=fit.coords, genomes=fit.genomes, selected=fit.selected,
                       variant=spec.variant, penalty_weight=spec.penalty_weight, iteration=1,
                       space=fit.space, descriptors=fit.descriptors)
        if continued is None:
            s = _resume(spec, state, t)
            s.apply(dec)
            s.illuminate(spec.generations_after, progress=False)
        else:
            # The same archive `apply` + `illuminate` give: the decision
            # neither re-scores nor seeds (tests/experiments/test_experiments.py).
            s = _resume(spec, continued, t)
            t0 -= float(continued["continuation_seconds"]) / max(int(sharers), 1)
        threshold = fitted.get("rule_threshold")
        user = selector(spec.task, spec.exit, None if threshold is None else float(threshold))
        m = selection_metrics(s.archive, user, dec)
        row.update(correct=m["correct"], incorrect=m["incorrect"], drift=m["drift"], elites=m["elites"],
                   selected=int(fit.selected.sum()))
        # What the user gets: the median raw objective (path or trajectory
        # length, lower is better) of the elites that take the selected exit,
        # to weigh what a rule costs in quality.
        hit = user(s.archive)
        raw = s.archive.data("dict", fields="raw_objective")
        row["objective"] = float(np.median(raw[hit])) if hit.any() else np.nan
        if "fit_seconds" in fitted:
            row["fit_seconds"] = float(fitted["fit_seconds"])
        if spec.exit_rule == "crossing+first-goal":
            row.update(first_goal_metrics(t, s.archive, spec.exit))
    if spec.exit_rule == "crossing+first-goal":
        row.setdefault("correct_first_goal", np.nan)
        row.setdefault("incorrect_first_goal", np.nan)
    # The kernels of every process whose work the row holds (they differ
    # only on a cluster of unlike machines).
    row["blas"] = blas.join([blas.kernels(), fitted.get("blas"), (continued or {}).get("blas")])
    row["seconds"] = time.perf_counter() - t0
    return row


#: ``--quick`` budgets (first iteration, continuation): a first look in
#: seconds per run instead of the paper's 8192/2048 + 4096 generations.
QUICK_BUDGET = {"planning": (1024, 256), "control": (128, 64), "airfoil": (128, 64)}


def with_children(specs, children: int | None) -> list:
    """``specs`` with ``children`` per generation in both iterations
    (``None``: unchanged)."""
    from dataclasses import replace

    return list(specs) if children is None else [replace(s, children=children) for s in specs]


def budget(task: str, *, quick=False, generations=None, generations_after=None) -> tuple[int, int]:
    """Generations of the first iteration and of the continuation: the
    paper's (docs/design.md §5), the quick ones, or the given ones."""
    p = paper_settings(task)
    g, a = QUICK_BUDGET[task] if quick else (p.generations, p.generations_after)
    g = g if generations is None else int(generations)
    a = a if generations_after is None else int(generations_after)
    if g < 0 or a < 0:
        raise ValueError(f"generations must be >= 0, got {g} and {a}")
    return g, a


def check_replicates(replicates) -> list[int]:
    """``replicates``: a count (``6`` → 0..5) or a list of replicate indices."""
    if isinstance(replicates, (int, np.integer)):
        if replicates < 1:
            raise ValueError(f"replicates must be 1 or more, got {replicates}")
        return list(range(int(replicates)))
    reps = [int(r) for r in replicates]
    if not reps or min(reps) < 0:
        raise ValueError(f"replicates must be a count >= 1 or replicate indices >= 0, got {replicates!r}")
    return reps
