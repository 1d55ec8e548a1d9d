"""A designer's decision: the selection of an archive's elites, the map
and T̂ it was made on, and the drift d(x) of any candidate from it (paper
§3, docs/design.md §6 steps 3–4).

    δ_S = min_{s ∈ S} ‖T̂(x) − A'(s)‖,  δ_S̄ = min_{s ∈ S̄} ‖T̂(x) − A'(s)‖,
    d(x) = δ_S / (δ_S + δ_S̄) ∈ [0, 1]            (d = 0.5 when both are 0)

Scoring a batch is the hot path (it runs on every child), so the GP mean and
the nearest-neighbour distances are computed in Rust
(``udqd._core.DriftModel``), one call per batch with the GIL released; the
scikit-learn path (``drift_sklearn``) is the reference it is tested against.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from .. import variants
from .._checks import float_array
from .._core import DriftModel
from ..tasks.base import DEFAULT_SETTINGS as _PAPER
from .projection import ProjectionModel, _check_format
from .tsne import project

__all__ = ["SPACES", "Decision", "archive_drift"]

#: What a decision's model is fit on: the genomes (the paper) or the
#: elites' behaviour descriptors (docs/design.md §8).
SPACES = ("genome", "behaviour")

_FORMAT_DECISION = "udqd.decision/1"


def _mask(selected, m: int) -> np.ndarray:
    s = np.asarray(selected)
    if s.ndim != 1 or s.shape[0] != m:
        raise ValueError(f"selected must be a boolean mask of shape ({m},), got shape {s.shape}")
    if s.dtype != bool:
        if not np.issubdtype(s.dtype, np.number) or not np.all((s == 0) | (s == 1)):
            raise TypeError(f"selected must be a boolean mask, got dtype {s.dtype}")
        s = s.astype(bool)
    n_sel = int(s.sum())
    if n_sel == 0:
        raise ValueError("the selection is empty: drift is undefined without a selected member")
    if n_sel == m:
        raise ValueError("the selection holds every member: drift is undefined without a deselected member")
    return np.ascontiguousarray(s)


def _checked_members(genomes, selected, variant: str, space: str, descriptors, penalty_weight):
    """A decision's members, selection, variant, space and weight, checked
    (whether the decision is built whole or fit): (genomes, mask,
    descriptors or None, weight)."""
    x = float_array(genomes, "genomes", ndim=2, allow_empty=False)
    m = x.shape[0]
    if space not in SPACES:
        raise ValueError(f"space must be one of {SPACES}, got {space!r}")
    if space == "behaviour":
        if descriptors is None:
            raise ValueError("a behaviour-space decision needs the members' descriptors")
        descriptors = float_array(descriptors, "descriptors", ndim=2)
        if descriptors.shape[0] != m:
            raise ValueError(f"descriptors has {descriptors.shape[0]} rows but genomes has {m}")
    elif descriptors is not None:
        raise ValueError("descriptors belong to behaviour-space decisions (space='behaviour')")
    s = _mask(selected, m)
    variants.get(variant)  # ValueError naming the known variants
    w = float(penalty_weight)
    if not (np.isfinite(w) and w >= 0):
        raise ValueError(f"penalty_weight must be finite and >= 0, got {penalty_weight!r}")
    return x, s, descriptors, w


@dataclass(eq=False)
class Decision:
    """One user decision: the projection model T̂ of the archive at the time,
    the archive members' t-SNE coordinates, their genomes and the selection.

    ``variant`` is how the loop uses it: ``"udhm"`` and ``"combined"``
    penalise the objective (:func:`~udqd.udhm.penalty.penalized_objective`), ``"seeding"`` and
    ``"combined"`` seed the next archive with the selected members,
    ``"none"`` does neither (drift can still be measured). ``active = False``
    retracts the decision. Treat the arrays as read-only.

    Drift of a candidate x (:meth:`drift`) is computed on T̂(x), for every x,
    archive members included: the paper's model replaces t-SNE by T̂ so that
    a decision scores any genome the same way, and a child identical to its
    parent gets its parent's score. A member's drift is therefore 0 (selected)
    or 1 (deselected) only up to the GP's residual at that member — close when
    the selection is a coherent region of the map, not exact.
    ``drift(x, exact_members=True)`` uses the stored t-SNE coordinate for rows
    that equal an archive member exactly, which makes those 0 and 1 exactly.

    ``space="behaviour"``: the map and T̂ were made from the members'
    ``descriptors`` (m, D) instead of their genomes; :meth:`drift` then needs
    the candidates' descriptors (``descriptors=``, or the ``describe``
    function a design session attaches: genomes → descriptors). ``genomes``
    still names the members (the archive the decision was made on).
    """

    model: ProjectionModel
    coords: np.ndarray
    genomes: np.ndarray
    selected: np.ndarray
    variant: str = "combined"
    penalty_weight: float = _PAPER.penalty_weight
    iteration: int = 0
    active: bool = True
    space: str = "genome"
    descriptors: Optional[np.ndarray] = None
    #: genomes (k, n) → descriptors (k, D); not saved (the session attaches its task's).
    describe: Optional[Callable] = field(default=None, repr=False)
    _cache: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self):
        self.genomes, self.selected, self.descriptors, self.penalty_weight = _checked_members(
            self.genomes, self.selected, self.variant, self.space, self.descriptors, self.penalty_weight)
        m = self.genomes.shape[0]
        self.coords = float_array(self.coords, "coords", ndim=2, width=2)
        if self.coords.shape[0] != m:
            raise ValueError(f"coords has {self.coords.shape[0]} rows but genomes has {m}")
        if self.model.dim != self.inputs.shape[1]:
            raise ValueError(f"the model maps {self.model.dim}-D points but the members' "
                             f"{'descriptors' if self.space == 'behaviour' else 'genomes'} are {self.inputs.shape[1]}-D")
        self.iteration = int(self.iteration)
        self.active = bool(self.active)

    @classmethod
    def fit(cls, genomes, selected, *, variant: str = "combined", penalty_weight: float = _PAPER.penalty_weight, coords=None, perplexity: float = _PAPER.perplexity, seed: int = 0, iteration: int = 0, method: str = "auto", space: str = "genome", descriptors=None, model: Optional["ProjectionModel"] = None) -> "Decision":
        """Project ``genomes`` (m, n) with t-SNE (unless ``coords`` (m, 2) are
        given), fit T̂ and record the selection mask ``selected`` (m,).
        ``space="behaviour"``: project and fit the members' ``descriptors``
        (m, D) instead. ``model``: a T̂ already fit on these members (its
        training inputs and coordinates are used; neither t-SNE nor the GPs
        run): the model does not depend on the selection, so several
        selections of one archive can share it."""
        # The decision's own checks, before t-SNE and the GPs run.
        x, s, descriptors, penalty_weight = _checked_members(genomes, selected, variant, space, descriptors, penalty_weight)
        m = x.shape[0]
        inputs = descriptors if space == "behaviour" else x
        if model is not None:
            if not isinstance(model, ProjectionModel):
                raise TypeError(f"model must be a ProjectionModel, got {type(model).__name__}")
            if model.training_genomes.shape != inputs.shape or not np.array_equal(model.training_genomes, inputs):
                raise ValueError("the model was fit on other members (its training inputs differ)")
            if coords is not None and not np.array_equal(float_array(coords, "coords", ndim=2, width=2), model.training_coords):
                raise ValueError("coords differ from the model's training coordinates")
            coords = model.training_coords
        elif coords is None:
            coords = project(inputs, perplexity=perplexity, seed=seed, method=method)
        else:
            coords = float_array(coords, "coords", ndim=2, width=2)
            if coords.shape[0] != m:
                raise ValueError(f"coords has {coords.shape[0]} rows but genomes has {m}")
        if model is None:
            model = ProjectionModel.fit(inputs, coords, seed=seed)
        return cls(model=model, coords=coords, genomes=x, selected=s, variant=variant, penalty_weight=penalty_weight,
                   iteration=iteration, space=space, descriptors=descriptors)

    @property
    def inputs(self) -> np.ndarray:
        """What the model was fit on: the members' genomes, or their
        descriptors in behaviour space."""
        return self.descriptors if self.space == "behaviour" else self.genomes

    @property
    def rule(self) -> str:
        """The name of the rule by which the drift steers: ``"weighted"``,
        ``"feasibility"``, ``"lexicographic"``, ``"calibrated"`` or one
        registered later (:mod:`udqd.udhm.rules`)."""
        return variants.get(self.variant).rule

    @property
    def gate(self) -> bool:
        """Whether candidates with drift ≥ ½ are kept out of the archive
        (:attr:`udqd.variants.Variant.gate`)."""
        return variants.get(self.variant).gate

    # -- scoring -----------------------------------------------------------

    @property
    def penalizes(self) -> bool:
        """Whether this decision adds to the penalty (active, and its variant penalises)."""
        return self.active and variants.get(self.variant).penalizes

    @property
    def seeds(self) -> bool:
        """Whether acting on this decision seeds the archive with its selection."""
        return variants.get(self.variant).seeds

    def _core(self) -> DriftModel:
        key = (id(self.model), id(self.coords), self.coords.shape, id(self.selected), self.selected.tobytes())
        if self._cache.get("key") != key:
            self._cache.clear()
            self._cache["core"] = DriftModel(self.model.training_genomes, self.model.alpha, self.model.y_mean, self.model.signal_variances, self.model.length_scales, self.coords, self.selected)
            self._cache["key"] = key
        return self._cache["core"]

    def held_out_drift(self) -> float:
        """The calibrated rule's threshold: the median drift of the selected
        elites when T̂ predicts each of them as if it had been left out of the
        fit (:meth:`ProjectionModel.leave_one_out`; drift against the map as
        it is). Candidates below it are as near the selection as a selected
        elite the model has not seen usually is. Cached."""
        self._core()  # drops the cache if the model or the selection changed
        if "held_out" not in self._cache:
            d = _drift_of_points(self.model.leave_one_out(), self.coords, self.selected)
            self._cache["held_out"] = float(np.median(d[self.selected]))
        return self._cache["held_out"]

    def _member_rows(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rows of x that equal an archive member, that member's index)."""
        lookup = self._cache.get("members")
        if lookup is None:
            lookup = {row.tobytes(): i for i, row in enumerate(self.genomes)}
            self._cache["members"] = lookup
        hits = [(r, lookup.get(row.tobytes())) for r, row in enumerate(x)]
        hits = [(r, i) for r, i in hits if i is not None]
        if not hits:
            return np.empty(0, int), np.empty(0, int)
        r, i = zip(*hits)
        return np.asarray(r), np.asarray(i)

    def _solutions(self, solutions) -> np.ndarray:
        return float_array(solutions, "solutions", ndim=2, width=self.genomes.shape[1])

    def _points(self, x: np.ndarray, descriptors) -> np.ndarray:
        """The model-space points of genomes ``x``: ``x`` itself, or in
        behaviour space their descriptors (given, or from ``describe``)."""
        if self.space == "genome":
            return x
        if descriptors is None:
            if self.describe is None:
                raise ValueError("a behaviour-space decision scores descriptors: pass descriptors= "
                                 "(or use the decision through its DesignSession, which describes genomes)")
            descriptors = self.describe(x) if len(x) else np.empty((0, self.descriptors.shape[1]))
        p = float_array(descriptors, "descriptors", ndim=2, width=self.descriptors.shape[1])
        if p.shape[0] != x.shape[0]:
            raise ValueError(f"{p.shape[0]} descriptors for {x.shape[0]} solutions")
        return p

    def drift(self, solutions, *, descriptors=None, exact_members: bool = False) -> np.ndarray:
        """d ∈ [0, 1] of each row of ``solutions`` (k, n) → (k,), in Rust
        (GP mean of both coordinates on one distance matrix, then nearest
        selected / deselected coordinates). d = 0.5 where both distances are
        0. ``exact_members``: see the class docstring. Agrees with
        :meth:`drift_sklearn` to ~1e-13 and is about ten times faster
        (docs/design.md §6, "Measurements"). In behaviour space the model
        scores ``descriptors`` (k, D) of the solutions (ignored in genome
        space)."""
        x = self._solutions(solutions)
        d = self._core().drift(self._points(x, descriptors))
        if exact_members and len(x):
            r, i = self._member_rows(x)
            if len(r):
                d[r] = self._core().drift_of_points(self.coords[i])
        return d

    def drift_sklearn(self, solutions, *, descriptors=None, exact_members: bool = False) -> np.ndarray:
        """:meth:`drift` via scikit-learn ``predict`` and scipy (reference)."""
        x = self._solutions(solutions)
        p = self.model.predict_sklearn(self._points(x, descriptors))
        if exact_members and len(x):
            r, i = self._member_rows(x)
            p[r] = self.coords[i]
        return _drift_of_points(p, self.coords, self.selected)

    def predict(self, points) -> np.ndarray:
        """T̂ of each row (k, n) → (k, 2): genomes, or in behaviour space descriptors."""
        return self.model.predict(points)

    # -- plain-array export ------------------------------------------------

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The decision as plain arrays and 0-d scalars/strings (safe for
        ``np.savez(..., allow_pickle=False)``)."""
        out = {
            "format": np.array(_FORMAT_DECISION),
            "genomes": self.genomes.copy(),
            "coords": self.coords.copy(),
            "selected": self.selected.copy(),
            "variant": np.array(self.variant),
            "penalty_weight": np.array(self.penalty_weight),
            "iteration": np.array(self.iteration),
            "active": np.array(self.active),
            "space": np.array(self.space),
        }
        if self.space == "behaviour":
            out["descriptors"] = self.descriptors.copy()
        for k, v in self.model.to_arrays().items():
            if k == "training_genomes" and np.array_equal(v, self.inputs):
                continue  # the same data as `genomes`: stored once
            if k == "training_coords" and np.array_equal(v, self.coords):
                continue
            out["model_" + k] = v
        return out

    @classmethod
    def from_arrays(cls, d) -> "Decision":
        """Inverse of :meth:`to_arrays` (a dict or an ``np.load`` result)."""
        _check_format(d, _FORMAT_DECISION, "a decision")
        try:
            # Files from before behaviour space hold no "space": genome.
            space = str(np.asarray(d["space"])) if "space" in d.keys() else "genome"
            if space not in SPACES:
                raise ValueError(f"decision space must be one of {SPACES}, got {space!r}")
            desc = d["descriptors"] if space == "behaviour" else None
            md = {k[len("model_"):]: d[k] for k in d.keys() if k.startswith("model_")}
            md.setdefault("training_genomes", desc if desc is not None else d["genomes"])
            md.setdefault("training_coords", d["coords"])
            model = ProjectionModel.from_arrays(md)
            return cls(model=model, coords=d["coords"], genomes=d["genomes"], selected=np.asarray(d["selected"]), variant=str(np.asarray(d["variant"])), penalty_weight=float(np.asarray(d["penalty_weight"])), iteration=int(np.asarray(d["iteration"])), active=bool(np.asarray(d["active"])), space=space, descriptors=desc)
        except KeyError as exc:
            raise ValueError(f"decision arrays lack {exc.args[0]!r}") from None

    def __repr__(self) -> str:
        m, n = self.genomes.shape
        return f"Decision(m={m}, n={n}, selected={int(self.selected.sum())}, variant={self.variant!r}, penalty_weight={self.penalty_weight}, iteration={self.iteration}, active={self.active}, space={self.space!r})"


def archive_drift(decision: Decision, archive, *, exact_members: bool = False) -> np.ndarray:
    """Drift of ``archive``'s elites (``archive.data()`` order) from
    ``decision``, in the decision's space: a behaviour-space decision reads
    the elites' descriptors from the archive's ``"descriptor"`` field when
    every elite has one, and describes the elites otherwise (its
    ``describe``)."""
    from ..tasks.base import DESCRIPTOR_FIELD

    sol = archive.data("dict", fields="solution")
    if not len(sol):
        return np.zeros(0)
    if getattr(decision, "space", "genome") == "genome":  # any object with drift(genomes)
        return decision.drift(sol, exact_members=True) if exact_members else decision.drift(sol)
    desc = None
    if DESCRIPTOR_FIELD in archive.extra_fields:
        desc = archive.data("dict", fields=DESCRIPTOR_FIELD)
        if np.isnan(desc).any():
            desc = None
    return decision.drift(sol, descriptors=desc, exact_members=exact_members)


def _drift_of_points(p: np.ndarray, coords: np.ndarray, selected: np.ndarray) -> np.ndarray:
    from scipy.spatial.distance import cdist

    ds = cdist(p, coords[selected]).min(axis=1)
    dd = cdist(p, coords[~selected]).min(axis=1)
    t = ds + dd
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(t > 0, ds / np.where(t > 0, t, 1.0), 0.5)
