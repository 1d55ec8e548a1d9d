"""Runs made of several steps: a designer's chain of decisions, a decision
taken back, a second round of selection.

A :class:`Job` is one such run. It starts, as a :class:`~udqd.experiments.runs.RunSpec`
does, from replicate r's first MAP-Elites iteration (shared by every job of
the replicate, as are the similarity map and T̂ of that archive) and gives
several rows of the results store, one per step it measures
(:attr:`Job.labels`); each row has its own key (:meth:`Job.row_key`), so a
finished job is skipped as a finished run is. What a job does is its
experiment module's ``run_job(job, state, projection) -> list[dict]``.

The helpers here are what those steps share: a design session on the first
iteration (:func:`session`), the chain's measures (:func:`measure`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from .. import __version__, variants
from .runs import EXIT_RULES, _hash, check_task, paper_settings


#: The behaviour model's descriptor per task, the one that works best there
#: (docs/results: control 85.6 % correct with multiscale against 64.8 % with
#: arc; planning 92.3 % with arc against 86.9 %).
BEHAVIOUR_DESCRIPTOR = {"planning": "arc", "control": "multiscale"}
_BEHAVIOUR_SUFFIX = " (behaviour model)"


def variant_label(space: str, variant: str) -> str:
    """How a report names a variant on a model space: ``"combined"`` on the
    genome model, ``"combined (behaviour model)"`` on the behaviour one."""
    return variant if space == "genome" else f"{variant}{_BEHAVIOUR_SUFFIX}"


def parse_variant_label(label: str) -> tuple[str, str]:
    """(space, variant) of a :func:`variant_label`."""
    if label.endswith(_BEHAVIOUR_SUFFIX):
        return "behaviour", label[: -len(_BEHAVIOUR_SUFFIX)]
    return "genome", label


def model_settings(task: str, label: str) -> dict:
    """``variant``, ``space`` and ``descriptor`` of a :class:`Job` for a
    :func:`variant_label` (the behaviour model on its task's
    :data:`BEHAVIOUR_DESCRIPTOR`)."""
    space, variant = parse_variant_label(label)
    if space == "genome":
        return dict(variant=variant, space=space, descriptor="arc")
    if task not in BEHAVIOUR_DESCRIPTOR:
        raise ValueError(f"the behaviour model needs a maze task's descriptors (planning or control); {task!r} has none")
    return dict(variant=variant, space=space, descriptor=BEHAVIOUR_DESCRIPTOR[task])


def labelled_variants(df):
    """``df`` with its ``variant`` column as :func:`variant_label` names, so
    that a summary grouped by variant keeps the two models apart."""
    if "space" not in df.columns or not len(df):
        return df
    return df.assign(variant=[variant_label(sp, v) for sp, v in zip(df["space"], df["variant"])])


@dataclass(frozen=True)
class Job:
    """Every setting that defines a run of several steps (and so its rows' keys).

    ``experiment`` names the module that runs it
    (``udqd.experiments.<experiment>.run_job``); ``params`` are its own
    settings as ``(name, value)`` pairs; ``labels`` the steps it records."""

    experiment: str
    task: str
    replicate: int
    exit: int
    variant: str
    generations: int
    generations_after: int
    mutation_rate: float
    penalty_weight: float
    labels: tuple
    params: tuple = ()
    seed: int = 0
    space: str = "genome"
    descriptor: str = "arc"
    children: int | None = None
    exit_rule: str = "crossing"
    version: str = field(default=__version__)

    def __post_init__(self):
        check_task(self.task)
        from ..tasks.maze_task import DESCRIPTORS
        from ..udhm import SPACES

        if not str(self.experiment).isidentifier():
            raise ValueError(f"experiment must be a module name, got {self.experiment!r}")
        variants.get(self.variant)
        if self.space not in SPACES:
            raise ValueError(f"space must be one of {SPACES}, got {self.space!r}")
        if self.descriptor not in DESCRIPTORS:
            raise ValueError(f"descriptor must be one of {DESCRIPTORS}, got {self.descriptor!r}")
        if self.exit_rule not in EXIT_RULES:
            raise ValueError(f"exit_rule must be one of {EXIT_RULES}, got {self.exit_rule!r}")
        for name in ("replicate", "generations", "generations_after"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if int(self.exit) < 1:
            raise ValueError(f"exit must be 1 or more, got {self.exit!r}")
        for name in ("mutation_rate", "penalty_weight"):
            v = float(getattr(self, name))
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {getattr(self, name)!r}")
            object.__setattr__(self, name, v)
        if not self.labels or len(set(self.labels)) != len(self.labels):
            raise ValueError(f"labels must be distinct and at least one, got {self.labels!r}")
        if self.children is not None:
            if isinstance(self.children, bool) or int(self.children) != self.children or int(self.children) < 1:
                raise ValueError(f"children must be an integer of at least 1, got {self.children!r}")
            paper = paper_settings(self.task).batch_size
            object.__setattr__(self, "children", None if int(self.children) == paper else int(self.children))
        for name in ("replicate", "exit", "generations", "generations_after", "seed"):
            object.__setattr__(self, name, int(getattr(self, name)))
        object.__setattr__(self, "labels", tuple(str(x) for x in self.labels))
        object.__setattr__(self, "params", tuple(sorted((str(k), v) for k, v in dict(self.params).items())))

    def settings(self) -> dict:
        """The job's settings as a row's columns (``params`` spread out)."""
        d = asdict(self)
        del d["labels"], d["params"]
        if d["children"] is None:
            del d["children"]
        d.update(dict(self.params))
        return d

    def param(self, name, default=None):
        return dict(self.params).get(name, default)

    @property
    def key(self) -> str:
        """Hash of all settings: the job's identity."""
        return _hash(dict(asdict(self), params=list(map(list, self.params)), labels=list(self.labels)))

    def row_key(self, label: str) -> str:
        """The identity of the row of step ``label``."""
        if label not in self.labels:
            raise ValueError(f"{label!r} is not a step of this job ({self.labels})")
        return _hash({"job": self.key, "label": label})

    @property
    def row_keys(self) -> tuple:
        return tuple(self.row_key(x) for x in self.labels)

    @property
    def first_key(self) -> str:
        """Identity of the first iteration the job continues (as a
        :class:`~udqd.experiments.runs.RunSpec`'s)."""
        d = dict(task=self.task, replicate=self.replicate, generations=self.generations, seed=self.seed,
                 version=self.version)
        if self.descriptor != "arc":
            d["descriptor"] = self.descriptor
        if self.children is not None:
            d["children"] = self.children
        return _hash(d)

    @property
    def projection_key(self) -> str:
        return _hash(dict(first=self.first_key, space=self.space, projection=True))

    @property
    def batch_size(self) -> int:
        return paper_settings(self.task).batch_size if self.children is None else self.children


def run_job(job: Job, state: dict, projection: dict) -> list[dict]:
    """Run ``job`` (its experiment's ``run_job``) and give its rows, each
    with the job's settings, its label, its key, the seconds it took and the
    BLAS kernels of the processes that made it."""
    import time
    from importlib import import_module

    from . import blas

    t0 = time.perf_counter()
    rows = import_module(f"{__package__}.{job.experiment}").run_job(job, state, projection)
    seconds = (time.perf_counter() - t0) / max(len(rows), 1)
    kernels = blas.join([blas.kernels(), projection.get("blas")])
    out = []
    for r in rows:
        label = r.pop("label")
        out.append(dict(job.settings(), **r, label=label, run_key=job.row_key(label), seconds=seconds, blas=kernels))
    if sorted(r["label"] for r in out) != sorted(job.labels):
        raise RuntimeError(f"{job.experiment} gave the steps {[r['label'] for r in out]}, its job has {job.labels}")
    return out


# -- what the steps share -------------------------------------------------------


def session(job: Job, state: dict):
    """A design session on the first iteration saved in ``state``, at the
    job's mutation rate and weight."""
    from ..map_elites import MapElites
    from ..session import DesignSession
    from .runs import _task

    me = MapElites.from_state(state, _task(job.task, job.replicate, job.descriptor))
    me.mutation_rate = job.mutation_rate
    return DesignSession.from_map_elites(me, penalty_weight=job.penalty_weight)


def projection_model(projection: dict):
    """T̂ of the first iteration (from :func:`~udqd.experiments.runs.fit_projection`)."""
    from ..udhm import ProjectionModel

    return ProjectionModel.from_arrays(projection)


def worst_drift(decisions, archive, session=None) -> np.ndarray:
    """Per elite the largest drift over ``decisions`` (the penalty's view
    of a chain: an elite is as far from the chain as from its farthest
    decision); zeros without decisions."""
    from ..udhm import archive_drift

    n = len(archive)
    out = np.zeros(n)
    for d in decisions:
        out = np.maximum(out, archive_drift(d, archive))
    return out


def measure(archive, selector, decisions=()) -> dict:
    """Correct %, incorrect % and coverage % of all cells for ``selector``
    (``archive -> mask``), the median of :func:`worst_drift` (NaN without
    decisions), and the filled cells."""
    cells = int(archive.cells)
    n = len(archive)
    hit = np.asarray(selector(archive), bool) if n else np.zeros(0, bool)
    drift = float(np.median(worst_drift(decisions, archive))) if decisions and n else float("nan")
    return {"correct": 100.0 * int(hit.sum()) / cells, "incorrect": 100.0 * int((~hit).sum()) / cells,
            "drift": drift, "coverage": 100.0 * n / cells, "elites": n}


def median_objective(archive, selector) -> float:
    """The median raw objective of the elites ``selector`` matches (what
    the user gets; NaN when none)."""
    if not len(archive):
        return float("nan")
    hit = np.asarray(selector(archive), bool)
    field = "raw_objective" if "raw_objective" in archive.extra_fields else "objective"
    raw = archive.data("dict", fields=field)
    return float(np.median(raw[hit])) if hit.any() else float("nan")


class All:
    """The conjunction of selectors: an elite matches when it matches every one."""

    def __init__(self, selectors, label: str | None = None):
        self.selectors = list(selectors)
        self.label = label or " and ".join(s.label for s in self.selectors)

    def __call__(self, archive) -> np.ndarray:
        out = np.ones(len(archive), bool)
        for s in self.selectors:
            out &= np.asarray(s(archive), bool)
        return out


class AtMost:
    """The elites whose raw objective is at most ``threshold`` (fixed when
    the designer selects, so that later archives are judged by the same rule)."""

    def __init__(self, threshold: float, label: str = "shorter half"):
        if not np.isfinite(threshold):
            raise ValueError(f"threshold must be finite, got {threshold!r}")
        self.threshold, self.label = float(threshold), str(label)

    def __call__(self, archive) -> np.ndarray:
        if not len(archive):
            return np.zeros(0, bool)
        field = "raw_objective" if "raw_objective" in archive.extra_fields else "objective"
        return archive.data("dict", fields=field) <= self.threshold
