"""A Pareto penalty: per cell the non-dominated set of (objective, drift)
instead of one penalised number (multi-objective MAP-Elites, MOME:
Pierrot et al., GECCO 2022; the paper's "a multiobjective approach could
disentangle the penalty from the fitness function").

Each cell keeps up to ``capacity`` solutions none of which is both better
(or equal) in objective and nearer (or equal) the selection than another;
when a front grows past its capacity, the member with the smallest
crowding distance (NSGA-II's, on the cell's front) goes, the two ends
never. The archive shows, per cell, the *representative*: the member with
the least drift whose objective is within ``tolerance`` of the cell's
best (relative: f ≤ f_best + tolerance·|f_best| when minimising), which is
what the designer sees, what the metrics measure and what breeds.

Fronts are small NumPy arrays kept per cell in Python: a generation offers
at most a batch of children to a few dozen cells, so the fronts cost
little beside the task, and the hot loop (evaluation) stays in Rust.
The fronts are not saved with a session: a loaded session starts each
cell's front from its elite.
"""

from __future__ import annotations

import numpy as np

from .tasks.base import DESCRIPTOR_FIELD, TaskResult

__all__ = ["CAPACITY", "TOLERANCE", "ParetoCells", "attach", "crowding_distance", "non_dominated"]

#: Solutions a cell's front keeps at most.
CAPACITY = 8
#: How much worse (relative) than the cell's best the presented member's
#: objective may be.
TOLERANCE = 0.25


def non_dominated(f, d) -> np.ndarray:
    """Mask of the points of (f, d), both minimised, that no other point
    dominates (as good in both, better in one); of identical points the
    first is kept."""
    f, d = np.asarray(f, np.float64), np.asarray(d, np.float64)
    # le[i, j]: point j is at least as good as point i in both
    le = (f[None, :] <= f[:, None]) & (d[None, :] <= d[:, None])
    strictly = le & ((f[None, :] < f[:, None]) | (d[None, :] < d[:, None]))
    same = np.tril(le & ~strictly, -1)  # an earlier identical point wins
    return ~(strictly.any(axis=1) | same.any(axis=1))


def crowding_distance(f, d) -> np.ndarray:
    """NSGA-II's crowding distance of the points of one front (the ends infinite)."""
    f, d = np.asarray(f, np.float64), np.asarray(d, np.float64)
    n = len(f)
    out = np.zeros(n)
    if n <= 2:
        return np.full(n, np.inf)
    for v in (f, d):
        order = np.argsort(v, kind="stable")
        span = v[order[-1]] - v[order[0]]
        out[order[0]] = out[order[-1]] = np.inf
        if span > 0:
            out[order[1:-1]] += (v[order[2:]] - v[order[:-2]]) / span
    return out


class ParetoCells:
    """The fronts of an archive's cells.

    Each front is a dict of arrays: every field of the archive's
    ``data("dict")`` (without ``index``), and ``_f`` (the objective,
    negated for a maximised task) and ``_d`` (the drift)."""

    def __init__(self, capacity: int = CAPACITY, tolerance: float = TOLERANCE, *, minimize: bool = True):
        if int(capacity) < 1:
            raise ValueError(f"capacity must be 1 or more, got {capacity!r}")
        if not (np.isfinite(tolerance) and tolerance >= 0):
            raise ValueError(f"tolerance must be a finite number >= 0, got {tolerance!r}")
        self.capacity, self.tolerance, self.minimize = int(capacity), float(tolerance), bool(minimize)
        self.fronts: dict[int, dict[str, np.ndarray]] = {}
        self._shown: dict[str, np.ndarray] = {}  # the representatives, one row per cell
        self._row: dict[int, int] = {}  # cell -> its row in _shown

    def offer(self, cells, records: dict, objective, drift) -> set:
        """Offer candidates (cell (k,), ``records`` field → (k, ...),
        objective (k,), drift (k,)) to their cells' fronts; returns the
        cells whose representative changed."""
        cells = np.asarray(cells, np.int64)
        f = np.asarray(objective, np.float64) * (1.0 if self.minimize else -1.0)
        d = np.asarray(drift, np.float64)
        changed = set()
        for c in np.unique(cells):
            c = int(c)
            rows = np.flatnonzero(cells == c)
            old = self.fronts.get(c)
            if old is not None:  # most children are dominated: drop them before merging
                fo, do = old["_f"], old["_d"]
                beaten = ((fo[None, :] <= f[rows, None]) & (do[None, :] <= d[rows, None])).any(axis=1)
                rows = rows[~beaten]
                if not len(rows):
                    continue
            new = {k: np.asarray(v)[rows] for k, v in records.items()}
            new["_f"], new["_d"] = f[rows], d[rows]
            merged = new if old is None else {k: np.concatenate([old[k], new[k]]) for k in old}
            keep = np.flatnonzero(non_dominated(merged["_f"], merged["_d"]))
            while len(keep) > self.capacity:
                cd = crowding_distance(merged["_f"][keep], merged["_d"][keep])
                keep = np.delete(keep, int(np.argmin(cd)))
            front = {k: v[keep] for k, v in merged.items()}
            self.fronts[c] = front
            rep = self.representative(front)
            row = {k: v[rep] for k, v in front.items() if not k.startswith("_")}
            if old is None or not all(np.array_equal(row[k], self._shown[k][self._row[c]]) for k in row):
                self._show(c, row)
                changed.add(c)
        return changed

    def _show(self, cell: int, row: dict) -> None:
        """Put ``row`` in the shown contents (one row per cell, grown as cells fill)."""
        if not self._shown:
            self._shown = {k: np.zeros((64,) + np.shape(v), np.asarray(v).dtype) for k, v in row.items()}
        if cell not in self._row:
            n = len(self._row)
            if n == len(next(iter(self._shown.values()))):
                self._shown = {k: np.concatenate([v, np.zeros_like(v)]) for k, v in self._shown.items()}
            self._row[cell] = n
        for k, v in row.items():
            self._shown[k][self._row[cell]] = v

    def representative(self, front: dict) -> int:
        """Row of the member shown: the least drift among those within the
        tolerance of the front's best objective."""
        f, d = front["_f"], front["_d"]
        best = f.min()
        ok = np.flatnonzero(f <= best + self.tolerance * abs(best))
        return int(ok[np.argmin(d[ok])])

    def contents(self) -> dict:
        """The representatives of every cell, as a ``data("dict")``-like
        mapping (for ``archive.replace_contents``)."""
        n = len(self._row)
        return {k: v[:n] for k, v in self._shown.items()}

    def sizes(self) -> np.ndarray:
        """Members per front."""
        return np.array([len(fr["_f"]) for fr in self.fronts.values()], dtype=np.int64)

    def members(self) -> dict:
        """Every member of every front: the records, ``cell``, ``objective``
        and ``drift`` (for the metrics of what the fronts hold)."""
        if not self.fronts:
            return {}
        out = {k: np.concatenate([fr[k] for fr in self.fronts.values()]) for k in next(iter(self.fronts.values()))
               if not k.startswith("_")}
        out["cell"] = np.concatenate([np.full(len(fr["_f"]), c) for c, fr in self.fronts.items()])
        out["drift"] = np.concatenate([fr["_d"] for fr in self.fronts.values()])
        return out


def _pareto_drift(session, solutions, descriptors=None) -> np.ndarray:
    """The largest drift over the session's active Pareto decisions."""
    out = np.zeros(len(solutions))
    for dec in session.active_decisions:
        if dec.rule == "pareto":
            out = np.maximum(out, dec.drift(solutions, descriptors=descriptors if dec.space == "behaviour" else None))
    return out


def attach(session, capacity: int = CAPACITY, tolerance: float = TOLERANCE) -> ParetoCells:
    """Give ``session`` (a :class:`~udqd.DesignSession` with a decision of
    rule ``"pareto"``) per-cell fronts: every elite starts its cell's front,
    and from then on each generation's valid children are offered to the
    fronts and the archive holds the representatives (raw objective as its
    objective, drift as its penalty). Returns the fronts (also
    ``session.pareto``)."""
    arch = session.archive
    cells = ParetoCells(capacity, tolerance, minimize=arch.minimize)
    d = arch.data("dict")
    base = getattr(session, "_pareto_base", session.map_elites.objective_transform)
    fields = ("solution", "objective", "measures") + tuple(arch.extra_fields)
    if len(d["solution"]):
        desc = session.elite_descriptors() if any(x.space == "behaviour" for x in session.active_decisions) else None
        raw = d["raw_objective"] if "raw_objective" in d else d["objective"]
        drift = _pareto_drift(session, d["solution"], desc)
        rec = {k: np.asarray(d[k]) for k in fields}
        rec["objective"] = raw
        if "penalty" in rec:
            rec["penalty"] = drift
        cells.offer(d["index"], rec, raw, drift)
        arch.replace_contents(cells.contents())

    def transform(solutions, res: TaskResult) -> TaskResult:
        out = base(solutions, res)
        if not any(x.rule == "pareto" for x in session.active_decisions):
            return out  # taken back: the usual insertion again
        ok = np.asarray(out.valid, bool)
        if ok.any():
            a = session.archive
            raw = np.asarray(out.extras.get("raw_objective", out.objective))[ok]
            desc = out.extras.get(DESCRIPTOR_FIELD)
            sol = np.asarray(solutions)[ok]
            drift = _pareto_drift(session, sol, None if desc is None else np.asarray(desc)[ok])
            have = dict(out.extras, solution=sol, objective=raw, measures=out.measures)
            rec = {k: (sol if k == "solution" else raw if k == "objective" else np.asarray(have[k])[ok])
                   for k in fields}
            if "penalty" in rec:
                rec["penalty"] = drift
            if cells.offer(a.index_of(rec["measures"]), rec, raw, drift):
                a.replace_contents(cells.contents())
        # The fronts decide the cells: nothing is inserted the usual way.
        return TaskResult(out.objective, out.measures, np.zeros(len(out.objective), bool), out.extras)

    session._pareto_base = base
    session.map_elites.objective_transform = transform
    session.pareto = cells
    return cells
