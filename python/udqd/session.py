"""The user driven QD loop (UDQD, paper Alg. 2): illuminate, let the user
select, model the selection, continue the search under the drift penalty
and/or from the selection."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from . import _checks, variants
from ._io import StateError, atomic_savez, atomic_write_text, load_npz
from .archives import ArchiveBase
from .map_elites import MapElites, check_task, default_archive, task_spec
from .tasks.base import DESCRIPTOR_FIELD, TaskResult, descriptor_dim, require_task
from .tasks.base import evaluate as evaluate_task
from .udhm import SPACES, Decision, ProjectionModel, penalized_objective, project
from .users import check_mask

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
        task: a :class:`~udqd.tasks.Task`.
        seed: seeds MAP-Elites, t-SNE and the GP fits.
        penalty_weight: default w_p of decisions (default:
            ``task.settings.penalty_weight``).
        perplexity: t-SNE perplexity of the similarity map (default:
            ``task.settings.perplexity``).
        dims: archive grid (default: ``task.settings.dims``); or pass
            ``archive`` (any udqd archive, e.g. a :class:`~udqd.CVTArchive`).
        space: what the similarity map and the selection model work on by
            default: ``"genome"`` (the paper) or ``"behaviour"`` (the task's
            behaviour descriptors, e.g. the maze tasks' resampled paths and
            trajectories; docs/design.md §8). :meth:`select` can override it
            per decision.
        **map_elites_options: passed to :class:`~udqd.MapElites`
            (``batch_size``, ``mutation_rate``, ``init``, ``n_init``, ...;
            ``emitters=[...]``: pyribs emitters make the children, and the
            session's drift penalty is applied before their archive and
            rankers see the objective, docs/pyribs.md; ``evaluator=`` a
            :class:`udqd.DaskEvaluator`: :meth:`illuminate` runs on a Dask
            cluster in a steady state, docs/expensive.md).

    Behaviour space: the elites' descriptors are kept in the archive's extra
    field ``"descriptor"`` (added when first needed); while a behaviour-space
    decision steers, MAP-Elites evaluates with descriptors (one evaluation
    gives both), and elites that were evaluated without are described once,
    when a map or a decision needs them.
    """

    def __init__(self, task, *, seed=0, penalty_weight=None, perplexity=None, dims=None, archive=None,
                 map_elites=None, space="genome", **map_elites_options):
        self.task = require_task(task)
        self.seed = int(seed)
        self.space = self._check_space(space)
        st = task.settings
        self.penalty_weight = float(st.penalty_weight if penalty_weight is None else penalty_weight)
        self.perplexity = float(st.perplexity if perplexity is None else perplexity)
        if not (np.isfinite(self.penalty_weight) and self.penalty_weight >= 0):
            raise ValueError(f"penalty_weight must be finite and >= 0, got {penalty_weight!r}")
        if not (np.isfinite(self.perplexity) and self.perplexity > 0):
            raise ValueError(f"perplexity must be finite and > 0, got {perplexity!r}")
        self.decisions: list[Decision] = []
        #: Free JSON-able notes saved with the session (the UI keeps its
        #: decision history metrics here, so one atomic file holds it all).
        self.notes: dict = {}
        self.iteration = 0
        self._map_cache = None
        self._model_cache = None
        if map_elites is None:
            if archive is None:
                archive = default_archive(task, dims=dims, extra_fields=SESSION_FIELDS)
            elif dims is not None:
                raise TypeError("pass dims or an archive, not both")
            map_elites = MapElites(task, archive, seed=self.seed, **map_elites_options)
        elif map_elites_options or archive is not None:
            raise TypeError("pass MapElites options (and an archive) or a MapElites, not both")
        self.map_elites = map_elites
        self.map_elites.objective_transform = self._transform
        if not all(k in self.map_elites.archive.extra_fields for k in SESSION_FIELDS):
            self._adopt_archive()

    def _check_space(self, space) -> str:
        if space not in SPACES:
            raise ValueError(f"space must be one of {SPACES}, got {space!r}")
        if space == "behaviour" and descriptor_dim(self.task) is None:
            raise ValueError(f"{type(self.task).__name__} declares no behaviour descriptor: use space='genome' "
                             "(or give the task descriptor_dim and evaluate_descriptors; see udqd.tasks.Task)")
        return space

    @classmethod
    def from_map_elites(cls, me: MapElites, **kwargs) -> "DesignSession":
        """Continue a plain MAP-Elites run (e.g. a ``udqd illuminate``
        checkpoint) as a design session; its generations count as the first
        iteration."""
        s = cls(me.task, map_elites=me, seed=me.seed, **kwargs)
        s.iteration = 1 if me.generation > 0 else 0
        return s

    def _adopt_archive(self):
        """Give the archive the session's extras (same kind and settings)."""
        old = self.map_elites.archive
        d = old.data("dict")
        new = old.copy_empty(extra_fields=dict(old.extra_fields, **SESSION_FIELDS))
        extras = {k: d[k] for k in old.extra_fields}
        new.add(d["solution"], d["objective"], d["measures"], raw_objective=d["objective"],
                penalty=np.zeros(len(d["objective"])), **extras)
        self.map_elites.archive = new

    # -- the objective -------------------------------------------------------

    @property
    def active_decisions(self) -> list[Decision]:
        return [d for d in self.decisions if d.active]

    def _penalize(self, objective, solutions, descriptors=None, with_rejected=False):
        return penalized_objective(objective, solutions, self.decisions, minimize=self.archive.minimize,
                                   descriptors=descriptors, with_rejected=with_rejected)

    def _describes(self) -> bool:
        """Whether a behaviour-space decision steers the search now."""
        return any(d.penalizes and d.space == "behaviour" for d in self.decisions)

    def describe(self, solutions) -> np.ndarray:
        """Behaviour descriptors (N, D) of ``solutions`` (one evaluation)."""
        return evaluate_task(self.task, solutions, descriptors=True).extras[DESCRIPTOR_FIELD]

    def _sync_descriptors(self):
        """MAP-Elites evaluates with descriptors exactly while a
        behaviour-space decision steers; the archive keeps them then."""
        need = self._describes()
        if need and DESCRIPTOR_FIELD not in self.archive.extra_fields:
            self._add_descriptor_field()
        self.map_elites.descriptors = need
        for d in self.decisions:
            if d.space == "behaviour" and d.describe is None:
                d.describe = self.describe

    def _add_descriptor_field(self):
        """Give the archive the ``descriptor`` field (NaN = not described yet)."""
        old = self.archive
        d = old.data("dict")
        dim = descriptor_dim(self.task)
        new = old.copy_empty(extra_fields=dict(old.extra_fields, **{DESCRIPTOR_FIELD: ((dim,), np.float64)}))
        extras = {k: d[k] for k in old.extra_fields}
        extras[DESCRIPTOR_FIELD] = np.full((len(d["objective"]), dim), np.nan)
        new.add(d["solution"], d["objective"], d["measures"], **extras)
        self.map_elites.archive = new

    def elite_descriptors(self) -> np.ndarray:
        """The elites' behaviour descriptors (elites, D) in ``archive.data()``
        order; elites not described yet are evaluated once (one batch) and
        their descriptors kept in the archive."""
        if descriptor_dim(self.task) is None:
            raise ValueError(f"{type(self.task).__name__} declares no behaviour descriptor")
        if DESCRIPTOR_FIELD not in self.archive.extra_fields:
            self._add_descriptor_field()
        d = self.archive.data("dict")
        desc = d[DESCRIPTOR_FIELD]
        missing = np.isnan(desc).any(axis=1)
        if missing.any():
            desc = desc.copy()
            desc[missing] = self.describe(d["solution"][missing])
            d[DESCRIPTOR_FIELD] = desc
            self.archive.replace_contents(d)
        return desc

    def elite_drift(self, decision: Decision) -> np.ndarray:
        """Drift of the current elites from ``decision`` (in its space), in
        ``archive.data()`` order."""
        sol = self.archive.data("dict", fields="solution")
        if not len(sol):
            return np.zeros(0)
        desc = self.elite_descriptors() if decision.space == "behaviour" else None
        return decision.drift(sol, descriptors=desc)

    def _transform(self, solutions, res: TaskResult) -> TaskResult:
        """The penalised objective of the (valid) solutions about to be
        inserted; a gated decision marks the ones it keeps out invalid."""
        raw = res.objective
        obj, pen, valid = raw, np.zeros(len(raw)), res.valid
        desc = res.extras.get(DESCRIPTOR_FIELD)
        if desc is None and len(raw) and self._describes():
            # An evaluation that did not ask for descriptors (a caller's own
            # tell()): describe these solutions now.
            desc = self.describe(solutions)
        if len(raw) and any(d.penalizes for d in self.decisions):
            obj, pen, rejected = self._penalize(raw, solutions, desc, with_rejected=True)
            valid = valid & ~rejected
        extras = dict(res.extras, raw_objective=raw, penalty=pen)
        if DESCRIPTOR_FIELD in self.archive.extra_fields:
            extras[DESCRIPTOR_FIELD] = desc if desc is not None else np.full(
                (len(raw), descriptor_dim(self.task)), np.nan)
        else:
            extras.pop(DESCRIPTOR_FIELD, None)
        return TaskResult(obj, res.measures, valid, extras)

    def _rescore(self):
        """Re-score every elite under the current decisions; they compete again."""
        a = self.archive
        if not len(a):
            return
        desc = self.elite_descriptors() if self._describes() else None
        d = a.data("dict")
        d["objective"], d["penalty"] = self._penalize(d["raw_objective"], d["solution"], desc)
        a.replace_contents(d)
        # The map cache is keyed by the solutions, which re-scoring keeps.

    # -- the loop --------------------------------------------------------------

    @property
    def archive(self) -> ArchiveBase:
        return self.map_elites.archive

    def illuminate(self, generations: int, *, progress=True, callback=None):
        """Run MAP-Elites for ``generations`` under the active decisions."""
        self.map_elites.run(generations, progress=progress, callback=callback)
        self.iteration += 1
        self._map_cache = self._model_cache = None
        return self.archive

    def similarity_map(self, space=None):
        """The archive's elites with their t-SNE coordinates (columns
        ``tsne_0``, ``tsne_1``), as a pandas DataFrame in ``archive.data()``
        order; cached until the archive changes. ``space``: t-SNE of the
        genomes or of the behaviour descriptors (default: the session's
        ``space``)."""
        space = self.space if space is None else self._check_space(space)
        sol = self.archive.data("dict", fields=["solution"])["solution"]
        points = self.elite_descriptors() if space == "behaviour" else sol
        df = self.archive.data("pandas")
        key = (space, self.map_elites.generation, len(sol), hash(sol.tobytes()))
        if self._map_cache is None or self._map_cache[0] != key:
            coords = project(points, perplexity=self.perplexity, seed=self.seed + self.iteration)
            self._map_cache = (key, coords)
        coords = self._map_cache[1]
        df.insert(1, "tsne_0", coords[:, 0])
        df.insert(2, "tsne_1", coords[:, 1])
        return df

    def app(self, directory=None, *, port: int = 0, width="100%", height: int = 900):
        """Start the web app (``udqd ui``) over this session in a background
        thread and return its handle; as the last line of a notebook cell it
        shows the page inline. The session is saved to ``directory``
        (default: a new temporary folder) after every change; ``handle.stop()``
        stops the app. Needs the ``ui`` extra."""
        import importlib

        # The web app is an optional extra that builds on the session: loaded
        # by name on first use, so the session never depends on it.
        notebook = importlib.import_module("udqd.ui.notebook")
        return notebook.start_app(self, directory, port=port, width=width, height=height)

    def prototypes(self, space=None, *, method: str = "hdbscan", min_samples: int = 4, eps=None):
        """The similarity map's classes, each with its medoid as prototype
        (HDBSCAN, or ``method="dbscan"`` with ε at the elbow of the
        4-nearest-neighbour distances; see :mod:`udqd.prototypes`). A pandas DataFrame, largest class first:
        ``cluster``, ``row`` (the medoid's row in ``archive.data()`` order),
        ``index`` (its cell) and ``size``."""
        from .prototypes import find_prototypes

        df = self.similarity_map(space)
        _, table = find_prototypes(df[["tsne_0", "tsne_1"]].to_numpy(), method=method, min_samples=min_samples,
                                   eps=eps)
        table.insert(2, "index", df["index"].to_numpy()[table["row"].to_numpy()].astype(np.int64))
        return table

    def projection_model(self, space=None) -> ProjectionModel:
        """T̂ fit on the current :meth:`similarity_map` (genomes, or the
        behaviour descriptors by ``space``). It does not depend on any
        selection, so it is fit once per archive and cached with the map:
        selecting again on the same archive does not refit it."""
        space = self.space if space is None else self._check_space(space)
        coords = self.similarity_map(space)[["tsne_0", "tsne_1"]].to_numpy()
        key = self._map_cache[0]
        if self._model_cache is None or self._model_cache[0] != key:
            inputs = self.elite_descriptors() if space == "behaviour" else self.archive.data("dict", fields=["solution"])["solution"]
            self._model_cache = (key, ProjectionModel.fit(inputs, coords, seed=self.seed + self.iteration))
        return self._model_cache[1]

    def select(self, mask, variant="combined", penalty_weight=None, space=None, model=None) -> Decision:
        """Record a selection of the current archive and act on it.

        ``mask``: bool (or 0/1) per elite in ``archive.data()`` order, True =
        selected. ``variant``: a name from :mod:`udqd.variants`: ``"none"``
        (record only), ``"udhm"`` (drift penalty), ``"seeding"`` (archive ←
        selection), ``"combined"`` (both), ``"feasibility"`` and
        ``"combined-feasibility"`` (the weight-free rule, without and with
        seeding), ``"strict"``, ``"combined-strict"`` and
        ``"combined-gated"`` (candidates nearer the deselection never enter;
        see :attr:`udqd.variants.Variant.gate`). ``space``: model the
        genomes or the behaviour descriptors (default: the session's
        ``space``); chained decisions may mix them.
        The model (t-SNE + GPs) is fit for every variant, so drift can be
        measured for all of them (once per archive: :meth:`projection_model`;
        ``model``: one fit on this archive elsewhere, e.g. shared by an
        experiment's selections). Returns the :class:`~udqd.Decision`.
        """
        variants.get(variant)  # ValueError naming the known variants
        space = self.space if space is None else self._check_space(space)
        n = len(self.archive)
        mask = check_mask(mask, n)
        if not mask.any() or mask.all():
            raise ValueError(f"select some but not all elites (got {int(mask.sum())} of {n})")
        if model is None:
            model = self.projection_model(space)
        desc = self.elite_descriptors() if space == "behaviour" else None
        d = self.archive.data("dict")
        w = self.penalty_weight if penalty_weight is None else float(penalty_weight)
        dec = Decision.fit(d["solution"], mask, variant=variant, penalty_weight=w,
                           seed=self.seed + self.iteration, iteration=self.iteration, space=space,
                           descriptors=desc, model=model)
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
        if decision.space == "behaviour":
            self._check_space("behaviour")
            if decision.descriptors.shape[1] != descriptor_dim(self.task):
                raise ValueError(f"the decision's descriptors have {decision.descriptors.shape[1]} numbers, "
                                 f"the task's {descriptor_dim(self.task)}")
        self.decisions.append(decision)
        if decision.seeds:
            self.archive.replace_contents({k: v[decision.selected] for k, v in d.items()})
        self._sync_descriptors()
        self._rescore()
        if decision.rule == "pareto":  # per-cell fronts of (objective, drift)
            from .pareto import attach

            attach(self)
        return decision

    def retract(self, decision: Decision):
        """Take a decision back: its penalty term goes and the archive is
        re-scored. (A seeding cannot be undone: the removed elites are gone.)"""
        if not any(decision is d for d in self.decisions):
            raise ValueError("that decision is not part of this session")
        decision.active = False
        self._sync_descriptors()
        self._rescore()

    def decision_table(self):
        """The decision history as a DataFrame (iteration, |S|, variant, weight, active, space)."""
        import pandas as pd

        return pd.DataFrame([
            {"iteration": d.iteration, "selected": int(d.selected.sum()), "members": len(d.selected),
             "variant": d.variant, "penalty_weight": d.penalty_weight, "active": d.active, "space": d.space}
            for d in self.decisions
        ])

    # -- saving ----------------------------------------------------------------

    def _summary(self, meta: dict) -> dict:
        return dict(meta, elites=len(self.archive), generation=self.map_elites.generation,
                    decision_table=self.decision_table().to_dict("records") if self.decisions else [])

    def save(self, directory) -> Path:
        """Write the whole session to ``directory``: ``session.npz`` holds
        everything (MapElites state with the RNG, archive, decisions and their
        models as plain arrays; no pickle) and is replaced atomically, so an
        interrupted save leaves the previous session intact;
        ``session.json`` is a readable summary written after it (and
        rewritten by :meth:`load` when a kill between the two left it
        describing the previous save)."""
        directory = Path(directory)
        arrays = self.state()
        atomic_savez(directory / "session.npz", **arrays)
        meta = json.loads(str(arrays["meta"]))
        atomic_write_text(directory / "session.json", json.dumps(self._summary(meta), indent=2))
        return directory

    def state(self) -> dict:
        """The whole session as plain arrays (what :meth:`save` writes;
        :meth:`from_state` rebuilds it): the MapElites state with its RNG,
        the decisions and their models, and ``meta`` (JSON)."""
        arrays = {f"me__{k}": v for k, v in self.map_elites.state().items()}
        for i, dec in enumerate(self.decisions):
            arrays.update({f"decision{i:03d}__{k}": v for k, v in dec.to_arrays().items()})
        arrays["meta"] = np.array(json.dumps(self._meta()))
        return arrays

    def _meta(self) -> dict:
        return {"format": _FORMAT, "seed": self.seed, "iteration": self.iteration,
                "penalty_weight": self.penalty_weight, "perplexity": self.perplexity,
                "decisions": len(self.decisions), "task": task_spec(self.task), "notes": self.notes,
                "space": self.space}

    @classmethod
    def load(cls, directory, task=None, *, evaluator=None) -> "DesignSession":
        """Open a session saved with :meth:`save`.

        Without ``task``, a built-in task (``planning``, ``control``, any
        registered name) is rebuilt from the plain settings saved with the
        session (:func:`udqd.tasks.registry.from_spec`). A session made with
        your own task is opened only with that task, made by your code now:
        ``DesignSession.load(directory, task=make_task())``; the file never
        names code to run, so udqd never imports what it says. ``task`` may
        also be the name you made it with (``task="mymod:make_task"``): that
        factory is then called with the session's saved settings. A given
        ``task`` must be the task the session was saved with (checked).
        ``evaluator`` (a :class:`udqd.DaskEvaluator`; never saved) is where
        the session's evaluations run from now on.

        Raises ``FileNotFoundError`` when there is no ``session.npz``,
        :class:`udqd.tasks.registry.SavedTaskError` when the session needs
        your task (the message names the factory it was made with), and
        ``ValueError`` (naming the file and the problem) for a damaged or
        edited one; every field is checked."""
        from .tasks.registry import SavedTaskError

        path = Path(directory) / "session.npz"
        if not path.exists():
            raise FileNotFoundError(f"no session at {directory} (missing session.npz)")
        arrays = load_npz(path, "udqd design session")
        try:
            s = cls.from_state(arrays, task, where=f"the session in {directory}", evaluator=evaluator)
        except SavedTaskError:
            raise
        except ValueError as exc:
            raise StateError(f"{path}: {exc}") from None
        s._refresh_summary(Path(directory))
        return s

    @classmethod
    def from_state(cls, arrays: dict, task=None, *, where: str = "this session", evaluator=None) -> "DesignSession":
        """The session whose :meth:`state` is ``arrays`` (``task`` and
        ``evaluator`` as in :meth:`load`; ``where`` names the source in error
        messages)."""
        saved_where = where
        where = "design session"
        meta = _checks.state_json(arrays, "meta", where)
        if meta.get("format") != _FORMAT:
            raise StateError(f"not a udqd design session (format {meta.get('format')!r}, expected {_FORMAT!r})")
        if "task" not in meta:
            raise ValueError(f"{where}: meta has no task spec")
        if task is None or isinstance(task, str):
            from .tasks.registry import from_spec

            task = from_spec(meta["task"], where=saved_where, given=task)
        else:
            check_task(meta["task"], task)
        m = f"{where} meta"
        seed = _checks.json_number(meta, "seed", m, integer_only=True)
        iteration = _checks.json_number(meta, "iteration", m, integer_only=True, minimum=0)
        penalty_weight = _checks.json_number(meta, "penalty_weight", m, minimum=0)
        perplexity = _checks.json_number(meta, "perplexity", m, minimum=np.nextafter(0, 1))
        n_dec = _checks.json_number(meta, "decisions", m, integer_only=True, minimum=0)
        stored = sorted({k.split("__", 1)[0] for k in arrays if k.startswith("decision")})
        if stored != [f"decision{i:03d}" for i in range(n_dec)]:
            raise StateError(f"{where}: meta says {n_dec} decisions, the file holds {len(stored)} ({stored[:5]}...)")
        space = meta.get("space", "genome")  # sessions from before behaviour space: genome
        if space not in SPACES:
            raise ValueError(f"{where}: meta space must be one of {SPACES}, got {space!r}")
        me_state = {k[4:]: v for k, v in arrays.items() if k.startswith("me__")}
        if str(me_state.get("format")) == "udqd.SailSearch/1":  # a session over SAIL (udqd.sail.SailSearch)
            from .sail import SailSearch

            me = SailSearch.from_state(me_state, task)
            if evaluator is not None:
                me.sail.evaluator = evaluator
        else:
            me = MapElites.from_state(me_state, task, evaluator=evaluator)
        s = cls(task, map_elites=me, seed=seed, penalty_weight=penalty_weight, perplexity=perplexity, space=space)
        for i in range(n_dec):
            pre = f"decision{i:03d}__"
            try:
                dec = Decision.from_arrays({k[len(pre):]: v for k, v in arrays.items() if k.startswith(pre)})
            except (TypeError, ValueError, KeyError) as exc:
                raise StateError(f"{where}: decision {i}: {exc}") from None
            if dec.genomes.shape[1:] != (task.solution_dim,):
                raise ValueError(f"{where}: decision {i} holds genomes of width {dec.genomes.shape[1:]}, "
                                 f"the task has {task.solution_dim}")
            if dec.space == "behaviour" and dec.descriptors.shape[1] != descriptor_dim(task):
                raise ValueError(f"{where}: decision {i} holds descriptors of width {dec.descriptors.shape[1]}, "
                                 f"the task's have {descriptor_dim(task)}")
            s.decisions.append(dec)
        s._sync_descriptors()
        s.iteration = iteration
        if any(d.rule == "pareto" for d in s.active_decisions):
            from .pareto import attach

            attach(s)  # the per-cell fronts again, each cell's saved elite starting its front
        notes = meta.get("notes") or {}
        if not isinstance(notes, dict):
            raise ValueError(f"{where}: meta notes must be a JSON object, got {type(notes).__name__}")
        s.notes = dict(notes)
        return s

    def _refresh_summary(self, directory: Path) -> None:
        """Rewrite ``session.json`` when it does not describe the loaded
        data (a kill between writing the data and the summary)."""
        summary = self._summary(self._meta())
        path = directory / "session.json"
        try:
            current = json.loads(path.read_text())
        except (OSError, ValueError):
            current = None
        if current != json.loads(json.dumps(summary)):
            try:
                atomic_write_text(path, json.dumps(summary, indent=2))
            except OSError:
                pass  # a read-only session still loads

    def __repr__(self) -> str:
        return (f"DesignSession(task={type(self.task).__name__}, iteration={self.iteration}, "
                f"elites={len(self.archive)}, decisions={len(self.decisions)})")
