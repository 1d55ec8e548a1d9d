"""The user driven QD loop (UDQD, paper Alg. 2): illuminate, let the user
select, model the selection, continue the search under the drift penalty
and/or from the selection."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ._io import atomic_savez, atomic_write_text
from .archive import GridArchive
from .map_elites import MapElites, default_archive, task_spec
from .tasks.base import TaskResult
from .udhm import VARIANTS, Decision, penalized_objective, project

_FORMAT = "udqd.DesignSession/1"
#: Extras the session keeps per elite beside the task's own.
SESSION_FIELDS = {"raw_objective": ((), np.float64), "penalty": ((), np.float64)}


class DesignSession:
    """An interactive design session around one task.

    >>> s = DesignSession(udqd.tasks.PathPlanning(), seed=0)
    >>> s.illuminate(8192)                         # first MAP-Elites iteration
    >>> mask = udqd.users.ExitSelector(1)(s.archive)
    >>> s.select(mask, variant="combined")         # model + penalty + seeding
    >>> s.illuminate(4096)                         # continue, steered

    Args:
        task: the task (any udqd task or object with the task interface).
        seed: seeds MAP-Elites, t-SNE and the GP fits.
        penalty_weight: default w_p of decisions (default: the task's
            ``default_penalty_weight``, else 10).
        perplexity: t-SNE perplexity of the similarity map.
        dims: archive grid.
        **map_elites_options: passed to :class:`~udqd.MapElites`
            (``batch_size``, ``mutation_rate``, ``init``, ``n_init``, ...).
    """

    def __init__(self, task, *, seed=0, penalty_weight=None, perplexity=30.0, dims=(30, 30),
                 map_elites=None, **map_elites_options):
        self.task = task
        self.seed = int(seed)
        if penalty_weight is None:
            penalty_weight = getattr(task, "default_penalty_weight", 10.0)
        self.penalty_weight = float(penalty_weight)
        self.perplexity = float(perplexity)
        self.decisions: list[Decision] = []
        #: Free JSON-able notes saved with the session (the UI keeps its
        #: decision history metrics here, so one atomic file holds it all).
        self.notes: dict = {}
        self.iteration = 0
        self._map_cache = None
        if map_elites is None:
            archive = default_archive(task, dims=dims, extra_fields=SESSION_FIELDS)
            map_elites = MapElites(task, archive, seed=self.seed, **map_elites_options)
        elif map_elites_options:
            raise TypeError("pass MapElites options or a MapElites, not both")
        self.map_elites = map_elites
        self.map_elites.objective_transform = self._transform
        if not all(k in self.map_elites.archive.extra_fields for k in SESSION_FIELDS):
            self._adopt_archive()

    @classmethod
    def from_map_elites(cls, me: MapElites, **kwargs) -> "DesignSession":
        """Continue a plain MAP-Elites run (e.g. a ``udqd illuminate``
        checkpoint) as a design session; its generations count as the first
        iteration."""
        s = cls(me.task, map_elites=me, seed=me.seed, **kwargs)
        s.iteration = 1 if me.generation > 0 else 0
        return s

    def _adopt_archive(self):
        old = self.map_elites.archive
        d = old.data("dict")
        fields = dict(old.extra_fields)
        fields.update(SESSION_FIELDS)
        new = GridArchive(old.solution_dim, old.dims, old.ranges, minimize=old.minimize,
                          qd_score_offset=old.qd_score_offset, extra_fields=fields)
        extras = {k: d[k] for k in old.extra_fields}
        new.add(d["solution"], d["objective"], d["measures"], raw_objective=d["objective"],
                penalty=np.zeros(len(d["objective"])), **extras)
        self.map_elites.archive = new

    # -- the objective -------------------------------------------------------

    @property
    def active_decisions(self) -> list[Decision]:
        return [d for d in self.decisions if d.active]

    def _penalize(self, objective, solutions):
        return penalized_objective(objective, solutions, self.decisions, minimize=self.archive.minimize)

    def _transform(self, solutions, res: TaskResult) -> TaskResult:
        """The penalised objective of the (valid) solutions about to be inserted."""
        raw = res.objective
        obj, pen = raw, np.zeros(len(raw))
        if len(raw) and any(d.penalizes for d in self.decisions):
            obj, pen = self._penalize(raw, solutions)
        extras = dict(res.extras, raw_objective=raw, penalty=pen)
        return TaskResult(obj, res.measures, res.valid, extras)

    def _rescore(self):
        """Re-score every elite under the current decisions; they compete again."""
        a = self.archive
        d = a.data("dict")
        if not len(d["index"]):
            return
        d["objective"], d["penalty"] = self._penalize(d["raw_objective"], d["solution"])
        a.replace_contents(d)
        # The map cache is keyed by the solutions, which re-scoring keeps.

    # -- the loop --------------------------------------------------------------

    @property
    def archive(self) -> GridArchive:
        return self.map_elites.archive

    def illuminate(self, generations: int, *, progress=True, callback=None):
        """Run MAP-Elites for ``generations`` under the active decisions."""
        self.map_elites.run(generations, progress=progress, callback=callback)
        self.iteration += 1
        self._map_cache = None
        return self.archive

    def similarity_map(self):
        """The archive's elites with their t-SNE coordinates (columns
        ``tsne_0``, ``tsne_1``), as a pandas DataFrame in ``archive.data()``
        order; cached until the archive changes."""
        import pandas as pd

        df = self.archive.data("pandas")
        sol = self.archive.data("dict", fields=["solution"])["solution"]
        key = (self.map_elites.generation, len(sol), hash(sol.tobytes()))
        if self._map_cache is None or self._map_cache[0] != key:
            coords = project(sol, perplexity=self.perplexity, seed=self.seed + self.iteration)
            self._map_cache = (key, coords)
        coords = self._map_cache[1]
        df.insert(1, "tsne_0", coords[:, 0])
        df.insert(2, "tsne_1", coords[:, 1])
        return df

    def select(self, mask, variant="combined", penalty_weight=None) -> Decision:
        """Record a selection of the current archive and act on it.

        ``mask``: bool (or 0/1) per elite in ``archive.data()`` order, True =
        selected. ``variant``: ``"none"`` (record only), ``"udhm"`` (drift
        penalty), ``"seeding"`` (archive ← selection), ``"combined"`` (both).
        The model (t-SNE + GPs) is fit for every variant, so drift can be
        measured for all of them. Returns the :class:`~udqd.Decision`.
        """
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        d = self.archive.data("dict")
        n = len(d["index"])
        mask = np.asarray(mask)
        if mask.shape != (n,):
            raise ValueError(f"mask must have one entry per elite ({n},), got shape {mask.shape}")
        if mask.dtype != bool:
            if not np.all(np.isin(mask, (0, 1))):
                raise ValueError("mask must be boolean (or 0/1)")
            mask = mask.astype(bool)
        if not mask.any() or mask.all():
            raise ValueError(f"select some but not all elites (got {int(mask.sum())} of {n})")
        coords = self.similarity_map()[["tsne_0", "tsne_1"]].to_numpy()
        w = self.penalty_weight if penalty_weight is None else float(penalty_weight)
        dec = Decision.fit(d["solution"], mask, variant=variant, penalty_weight=w, coords=coords,
                           seed=self.seed + self.iteration, iteration=self.iteration)
        return self.apply(dec)

    def apply(self, decision: Decision) -> Decision:
        """Act on a decision made on the current archive (its ``genomes`` are
        the archive's elites in ``archive.data()`` order): record it, seed the
        archive with its selection (``"seeding"``, ``"combined"``) and
        re-score. :meth:`select` fits the decision and calls this; experiments
        use it to try several variants with one fitted model."""
        d = self.archive.data("dict")
        if decision.genomes.shape != d["solution"].shape or not np.array_equal(decision.genomes, d["solution"]):
            raise ValueError("the decision was made on another archive (its genomes differ from the elites)")
        self.decisions.append(decision)
        if decision.variant in ("seeding", "combined"):
            self.archive.replace_contents({k: v[decision.selected] for k, v in d.items()})
        self._rescore()
        return decision

    def retract(self, decision: Decision):
        """Take a decision back: its penalty term goes and the archive is
        re-scored. (A seeding cannot be undone: the removed elites are gone.)"""
        if not any(decision is d for d in self.decisions):
            raise ValueError("that decision is not part of this session")
        decision.active = False
        self._rescore()

    def decision_table(self):
        """The decision history as a DataFrame (iteration, |S|, variant, weight, active)."""
        import pandas as pd

        return pd.DataFrame([
            {"iteration": d.iteration, "selected": int(d.selected.sum()), "members": len(d.selected),
             "variant": d.variant, "penalty_weight": d.penalty_weight, "active": d.active}
            for d in self.decisions
        ])

    # -- saving ----------------------------------------------------------------

    def save(self, directory) -> Path:
        """Write the whole session to ``directory``: ``session.npz`` holds
        everything (MapElites state with the RNG, archive, decisions and their
        models as plain arrays; no pickle) and is replaced atomically, so an
        interrupted save leaves the previous session intact;
        ``session.json`` is a readable summary beside it."""
        directory = Path(directory)
        arrays = {f"me__{k}": v for k, v in self.map_elites.state().items()}
        for i, dec in enumerate(self.decisions):
            arrays.update({f"decision{i:03d}__{k}": v for k, v in dec.to_arrays().items()})
        meta = {"format": _FORMAT, "seed": self.seed, "iteration": self.iteration,
                "penalty_weight": self.penalty_weight, "perplexity": self.perplexity,
                "decisions": len(self.decisions), "task": task_spec(self.task), "notes": self.notes}
        arrays["meta"] = np.array(json.dumps(meta))
        atomic_savez(directory / "session.npz", **arrays)
        summary = dict(meta, elites=len(self.archive), generation=self.map_elites.generation,
                       decision_table=self.decision_table().to_dict("records") if self.decisions else [])
        atomic_write_text(directory / "session.json", json.dumps(summary, indent=2))
        return directory

    @classmethod
    def load(cls, directory, task=None) -> "DesignSession":
        """Open a session saved with :meth:`save`. Without ``task`` the task
        is rebuilt from the spec saved with the session (the paper's tasks);
        a ``task`` passed in must be the task it was saved with (checked)."""
        path = Path(directory) / "session.npz"
        if not path.exists():
            raise FileNotFoundError(f"no session at {directory} (missing session.npz)")
        with np.load(path, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
        meta = json.loads(str(arrays.get("meta", "{}")))
        if meta.get("format") != _FORMAT:
            raise ValueError(f"{path} is not a udqd design session")
        if task is None:
            task = task_from_spec(meta.get("task", {}))
        me = MapElites.from_state({k[4:]: v for k, v in arrays.items() if k.startswith("me__")}, task)
        s = cls(task, map_elites=me, seed=meta["seed"], penalty_weight=meta["penalty_weight"],
                perplexity=meta["perplexity"])
        for i in range(meta["decisions"]):
            pre = f"decision{i:03d}__"
            s.decisions.append(Decision.from_arrays({k[len(pre):]: v for k, v in arrays.items() if k.startswith(pre)}))
        s.iteration = meta["iteration"]
        s.notes = dict(meta.get("notes") or {})
        return s

    def __repr__(self) -> str:
        return (f"DesignSession(task={type(self.task).__name__}, iteration={self.iteration}, "
                f"elites={len(self.archive)}, decisions={len(self.decisions)})")


def task_from_spec(spec: dict):
    """Rebuild one of the paper's tasks from its saved ``spec()``; raises
    ``ValueError`` for any other task (then pass the task yourself)."""
    # TODO(merge): use tasks.registry.from_spec
    from .map_elites import check_task
    from .presets import make_task

    names = {"PathPlanning": "planning", "Neurocontrol": "control"}
    if not isinstance(spec, dict) or spec.get("type") not in names:
        raise ValueError(f"cannot rebuild the task {spec!r} from its spec: pass the task to load()")
    kwargs = {k: v for k, v in spec.items() if k not in ("type", "maze")}
    for k in ("start", "beacon"):
        if k in kwargs:
            kwargs[k] = tuple(kwargs[k])
    try:
        task = make_task(names[spec["type"]], **kwargs)
    except TypeError as exc:
        raise ValueError(f"cannot rebuild the task from its spec {spec!r}: {exc}") from None
    check_task(spec, task)  # e.g. another maze than the default: pass the task
    return task
