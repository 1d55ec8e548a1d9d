"""The airfoil task: SAIL's PARSEC airfoils around the RAE2822, with drag
from NeuralFoil or XFOIL (Gaier, Asteroth, Mouret 2017; the design case of
the paper's authors)."""

from __future__ import annotations

import functools

import numpy as np

from ...drawing import Polylines
from ..base import BaseTask, TaskResult, TaskSettings
from . import neuralfoil as nf
from . import parsec
from . import xfoil as xf

#: The solvers an :class:`Airfoil` can use.
SOLVERS = ("neuralfoil", "xfoil")
#: Why a shape has no objective (the ``status`` extra): 0 evaluated, 1 its
#: geometry is invalid (never sent to a solver), 2 NeuralFoil's confidence is
#: below ``min_confidence``, then XFOIL's failures (:data:`xfoil.STATUS`) + 2.
STATUS = {0: "evaluated", 1: "invalid geometry", 2: "low confidence",
          **{k + 2: "xfoil " + v for k, v in xf.STATUS.items() if k}}
EVALUATED, INVALID_GEOMETRY, LOW_CONFIDENCE = 0, 1, 2
#: Chord stations of the behaviour descriptor (cosine spaced, both edges
#: left out: every outline passes through them alike).
DESCRIPTOR_STATIONS = parsec.cosspace(18)[1:-1]
#: The frame every outline is drawn in (chord units).
DRAW_BOUNDS = (-0.02, 1.02, -0.16, 0.2)


def drag_fit(cd, cl, area, base_area: float, base_cl: float) -> np.ndarray:
    """SAIL's ``dragFit`` (minimised): ``log(cD) · (1 − |A − A0| / A0)^7 ·
    liftPenalty``, with ``liftPenalty = (1 − |cL − cL0| / cL0)^2``, or 1 where
    cL > cL0."""
    cd, cl, area = (np.asarray(v, dtype=np.float64) for v in (cd, cl, area))
    area_penalty = (1 - np.abs(area - base_area) / base_area) ** 7
    lift_penalty = np.where(cl > base_cl, 1.0, (1 - np.abs(cl - base_cl) / base_cl) ** 2)
    return np.log(cd) * area_penalty * lift_penalty


def drag_fitness(cd, cl, area, base_area: float, base_cl: float) -> np.ndarray:
    """The task's objective (maximised, ≥ 0): ``−log(cD) · areaPenalty ·
    liftPenalty``, SAIL's :func:`drag_fit` negated, each factor clipped at 0
    so that a worse shape never scores higher: SAIL's area penalty (power 7)
    turns negative for an area over twice A0, its lift penalty (squared)
    grows again for a lift below 0, and −log(cD) is negative for cD over 1."""
    cd, cl, area = (np.asarray(v, dtype=np.float64) for v in (cd, cl, area))
    area_penalty = np.clip(1 - np.abs(area - base_area) / base_area, 0, None) ** 7
    lift_penalty = np.where(cl > base_cl, 1.0, np.clip(1 - np.abs(cl - base_cl) / base_cl, 0, None) ** 2)
    return np.maximum(-np.log(cd), 0.0) * area_penalty * lift_penalty


class Airfoil(BaseTask):
    """Shape an airfoil for low drag at the lift and area of the RAE2822
    (SAIL's PARSEC domain, docs/airfoil.md).

    Genome: the 10 free PARSEC parameters in [0, 1]
    (:data:`~udqd.tasks.airfoil.parsec.GENE_NAMES`), scaled to SAIL's
    ranges; the trailing edge is frozen at the RAE2822's. Genes outside
    [0, 1] are refused (ValueError). A shape whose surfaces cross, or whose
    crests sit more than 0.1 from their PARSEC targets, is invalid and never
    sent to a solver.

    Objective, **maximised**: the drag fitness ``−dragFit`` (SAIL's
    ``dragFit`` is ``log(cD) · areaPenalty · liftPenalty``, minimised and
    negative; udqd's selection penalty f · (1 − w_p · d) needs a
    non-negative objective, so the task maximises its negation). The two
    penalty factors are clipped at 0 (:func:`drag_fitness`). A0 and cL0 are the base shape's area
    and lift from the same solver, so each solver's objective is its own.

    Measures: the upper crest's position X_up and Z_up (genes 1 and 2, in
    [0, 1]); the default grid is 25 × 25 (SAIL's). Extras per shape:
    ``cd``, ``cl``, ``area``, ``confidence`` (NeuralFoil's
    ``analysis_confidence``; NaN with XFOIL), ``drag_fit`` (SAIL's value)
    and ``status`` (:data:`STATUS`).

    Args:
        solver: ``"neuralfoil"`` (default; one vectorised call per batch) or
            ``"xfoil"`` (one child process per shape, ``workers`` at once).
        re, alpha, mach: the flow; SAIL's Re 1e6 and α 2.7°. Mach 0 by
            default, so that both solvers model the same flow (NeuralFoil has
            no Mach input); SAIL's 0.5 is an option for XFOIL.
        model_size: NeuralFoil's network (``"xlarge"``, its default).
        min_confidence: shapes whose NeuralFoil confidence is below this are
            invalid (status 2). Default 0: every result counts and its
            confidence is kept to sort or filter by (docs/airfoil.md).
        xfoil, timeout, workers, fpe_shim: the XFOIL program, seconds per
            shape, processes at once and the floating-point shim
            (:class:`~udqd.tasks.airfoil.xfoil.Xfoil`).
    """

    minimize = False
    measure_ranges = ((0.0, 1.0), (0.0, 1.0))
    #: What the measures are, for axes and the app.
    measure_labels = ("upper crest x (X_up, scaled)", "upper crest height (Z_up, scaled)")
    #: Budgets scaled to this domain (docs/results/airfoil.md): 500 uniform
    #: initial shapes, then 512 generations of 32 children per iteration
    #: (16 000 solver calls; a NeuralFoil batch costs ~10 ms where a planner
    #: batch costs 0.2 ms, and after 256 generations the first iteration
    #: already fills ~90 % of the 625 cells); mutation σ 5 % of the range,
    #: the paper's sweep distance (SAIL's default is 10 %); w_p 5, the best
    #: of a short sweep over 0, 0.5, 1, 2 and 5 (benches/airfoil_penalty_sweep.py).
    settings = TaskSettings(init="uniform", n_init=500, mutation_rate=0.05, batch_size=32, generations=512,
                            generations_after=512, penalty_weight=5.0, dims=(25, 25), qd_score_offset=0.0)
    extra_fields = {"cd": ((), np.float64), "cl": ((), np.float64), "area": ((), np.float64),
                    "confidence": ((), np.float64), "drag_fit": ((), np.float64), "status": ((), np.int64)}
    #: Behaviour descriptor: the outline's height at 16 chord stations on each surface.
    descriptor_dim = 2 * len(DESCRIPTOR_STATIONS)

    def __init__(self, solver: str = "neuralfoil", *, re: float = 1e6, alpha: float = 2.7, mach: float = 0.0,
                 model_size: str = "xlarge", min_confidence: float = 0.0, xfoil: str | None = None,
                 timeout: float = 30.0, workers: int | None = None, fpe_shim: bool | str = True):
        super().__init__(len(parsec.GENE_NAMES), 0.0, 1.0)
        if solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
        for name, v in (("re", re), ("alpha", alpha), ("mach", mach), ("min_confidence", min_confidence),
                        ("timeout", timeout)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
                raise ValueError(f"{name} must be a finite number, got {v!r}")
        if re <= 0:
            raise ValueError(f"re must be positive, got {re!r}")
        if not 0 <= mach < 1:
            raise ValueError(f"mach must be in [0, 1), got {mach!r}")
        if solver == "neuralfoil" and mach != 0:
            raise ValueError("NeuralFoil has no Mach input: use mach=0, or solver='xfoil' for a compressible flow")
        if not 0 <= min_confidence <= 1:
            raise ValueError(f"min_confidence must be in [0, 1], got {min_confidence!r}")
        if model_size not in nf.MODEL_SIZES:
            raise ValueError(f"model_size must be one of {', '.join(nf.MODEL_SIZES)}, got {model_size!r}")
        self.solver = solver
        self.re, self.alpha, self.mach = float(re), float(alpha), float(mach)
        self.model_size = model_size
        self.min_confidence = float(min_confidence)
        self.timeout = float(timeout)
        self._xfoil = None
        if solver == "neuralfoil":
            nf.require_neuralfoil()
        else:
            self._xfoil = xf.Xfoil(re=self.re, alpha=self.alpha, mach=self.mach, timeout=self.timeout,
                                   workers=workers, executable=xfoil, fpe_shim=fpe_shim)

    def _spec_fields(self) -> dict:
        out = {"solver": self.solver, "re": self.re, "alpha": self.alpha}
        if self.mach:
            out["mach"] = self.mach
        if self.solver == "neuralfoil":
            out["model_size"] = self.model_size
            if self.min_confidence:
                out["min_confidence"] = self.min_confidence
        else:
            out["timeout"] = self.timeout
        return out

    def __repr__(self) -> str:
        return f"Airfoil(solver={self.solver!r}, re={self.re:g}, alpha={self.alpha:g}, mach={self.mach:g})"

    # -- geometry --------------------------------------------------------------

    def check_solutions(self, solutions) -> np.ndarray:
        """``solutions`` as a finite (N, 10) float64 array of genes in [0, 1],
        else a ValueError that names the first gene outside."""
        x = super().check_solutions(solutions)
        bad = (x < 0) | (x > 1)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise ValueError(f"airfoil genes must be in [0, 1]: solution {i} has {parsec.GENE_NAMES[j]} = "
                             f"{x[i, j]!r} (gene {j})")
        return x

    def geometry(self, solutions):
        """``(x, z_upper, z_lower, valid)`` of a batch: both surfaces at SAIL's
        200 cosine-spaced stations, and SAIL's validity."""
        g = self.check_solutions(solutions)
        if len(g) == 0:
            x = parsec.cosspace(parsec.N_POINTS)
            return x, np.empty((0, len(x))), np.empty((0, len(x))), np.empty(0, bool)
        with np.errstate(all="ignore"):
            x, zu, zl = parsec.surfaces(g)
        return x, zu, zl, parsec.validity(g, x, zu, zl)

    def outlines(self, solutions) -> np.ndarray:
        """Closed outlines (N, 399, 2) in Selig order, chord units."""
        x, zu, zl, _ = self.geometry(solutions)
        return parsec.outline(x, zu, zl)

    def draw(self, solutions) -> list:
        """One :class:`~udqd.drawing.Polylines` per solution: the closed outline."""
        out = []
        for o in self.outlines(solutions):
            o = np.nan_to_num(o)
            out.append(Polylines((np.vstack([o, o[:1]]),), bounds=DRAW_BOUNDS, closed=True))
        return out

    def descriptor(self, solutions, result: TaskResult) -> np.ndarray:
        """The outline resampled at fixed chord stations: the upper surface's
        heights at :data:`DESCRIPTOR_STATIONS`, then the lower's (32 numbers,
        chord units)."""
        g = self.check_solutions(solutions)
        if len(g) == 0:
            return np.empty((0, self.descriptor_dim))
        with np.errstate(all="ignore"):
            _, zu, zl = parsec.surfaces(g, DESCRIPTOR_STATIONS)
        return np.nan_to_num(np.hstack([zu, zl]))

    # -- aerodynamics ----------------------------------------------------------

    def solve(self, outlines) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(cl, cd, confidence, status)`` of outlines (N, P, 2) from the solver."""
        n = len(outlines)
        if self.solver == "neuralfoil":
            out = nf.evaluate(outlines, alpha=self.alpha, re=self.re, model_size=self.model_size)
            conf = out["analysis_confidence"]
            status = np.where(conf < self.min_confidence, LOW_CONFIDENCE, EVALUATED)
            return out["CL"], out["CD"], conf, status
        polar = self._xfoil.run(outlines)
        status = np.where(polar.status == xf.CONVERGED, EVALUATED, polar.status + 2)
        return polar.cl, polar.cd, np.full(n, np.nan), status

    @functools.cached_property
    def base(self) -> dict:
        """The RAE2822 base shape's ``area``, ``cl`` and ``cd`` (the solver's),
        the A0 and cL0 of the objective."""
        x, zu, zl = parsec.surfaces(parsec.BASE_GENOME[None])
        o = parsec.outline(x, zu, zl)
        cl, cd, conf, status = self.solve(o)
        if status[0] not in (EVALUATED, LOW_CONFIDENCE):  # the reference counts whatever min_confidence says
            raise RuntimeError(f"the {self.solver} solver gives no result for the RAE2822 base "
                               f"({STATUS[int(status[0])]}), so the objective has no reference lift")
        return {"area": float(parsec.area(o)[0]), "cl": float(cl[0]), "cd": float(cd[0])}

    def evaluate(self, solutions) -> TaskResult:
        """Evaluate a batch: geometry for all, the solver for the valid shapes only."""
        g = self.check_solutions(solutions)
        n = len(g)
        x, zu, zl, valid = self.geometry(g)
        cd, cl, area, conf, fit = (np.full(n, np.nan) for _ in range(5))
        status = np.full(n, INVALID_GEOMETRY, np.int64)
        idx = np.flatnonzero(valid)
        if len(idx):
            base = self.base
            o = parsec.outline(x, zu[idx], zl[idx])
            cl[idx], cd[idx], conf[idx], status[idx] = self.solve(o)
            area[idx] = parsec.area(o)
            ok = idx[status[idx] == EVALUATED]
            with np.errstate(all="ignore"):
                fit[ok] = drag_fit(cd[ok], cl[ok], area[ok], base["area"], base["cl"])
        good = status == EVALUATED
        objective = np.full(n, np.nan)
        if good.any():
            base = self.base
            objective[good] = drag_fitness(cd[good], cl[good], area[good], base["area"], base["cl"])
        measures = np.where(good[:, None], g[:, [1, 2]], np.nan)
        return TaskResult(objective, measures, good, {"cd": cd, "cl": cl, "area": area, "confidence": conf,
                                                        "drag_fit": fit, "status": status})

    def reasons(self, result: TaskResult) -> list[str]:
        """Each shape's ``status`` in words."""
        return [STATUS[int(s)] for s in result.extras["status"]]

