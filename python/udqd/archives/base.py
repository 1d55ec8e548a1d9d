"""What every udqd archive is: one elite per cell, stored and inserted in Rust.

An archive subclass only says how measures map to cells (a grid, the nearest
of a set of centroids, ...); the store, the extras, the statistics, sampling,
the state round trip and the lock live here. Names follow pyribs
(``add``, ``data``, ``stats``, ``sample_elites``, ``index_of``).

Behaviour shared by all archives, both deliberate differences from pyribs:

- A batch is inserted row by row, in order, and each row's ``status`` is
  relative to the archive as it is when that row goes in. So a row that
  improves on an earlier row of the same batch gets status 1, and a later
  row that loses to it gets 0 (pyribs compares every row with the archive as
  it was before the batch). The elites after a batch are the same as
  pyribs's: per cell, the first row with the best objective, if it beats the
  elite there.
- ``minimize=True`` makes lower objectives better; ``stats.qd_score`` is then
  ``Σ (qd_score_offset − objective)`` over the elites (for maximising it is
  pyribs's ``Σ (objective − qd_score_offset)``).

``insertion="pyribs"`` (what :mod:`udqd.pyribs`'s archives use) switches the
batch rule to pyribs's: every row compared with the archive as it was before
the batch. ``learning_rate`` and ``threshold_min`` make the archive CMA-MAE's
soft archive (per-cell thresholds, updated in Rust as the insertion is), in
either rule. The rest of pyribs's archive API is here too: the dtype
arguments, a ``solution_dim`` that is a shape, ``add_single``, ``retrieve``,
``data(fields, return_type)``, ``best_elite`` (docs/pyribs.md).

Archives are safe to share between threads: every read and write holds the
archive's lock, so concurrent adds run one after the other and a read sees
the archive before or after an add, never half of one.
"""

from __future__ import annotations

import enum
import functools
import threading
from dataclasses import dataclass
from typing import Any, Callable, ClassVar, Iterator, Mapping

import numpy as np

from .. import _checks
from .._io import StateError

__all__ = ["AddStatus", "ArchiveBase", "ArchiveStats", "EmptyArchiveError", "IMPROVED", "NEW", "NOT_ADDED",
           "from_state"]


class AddStatus(enum.IntEnum):
    """What an insertion did to a row (pyribs's ``AddStatus``)."""

    NOT_ADDED = 0
    IMPROVE_EXISTING = 1
    NEW = 2


NOT_ADDED = AddStatus.NOT_ADDED
IMPROVED = AddStatus.IMPROVE_EXISTING
NEW = AddStatus.NEW


class EmptyArchiveError(ValueError, IndexError):
    """Sampling from an empty archive (a ``ValueError`` as udqd raises, an
    ``IndexError`` as pyribs's archives raise)."""


#: ``insertion`` values: udqd's in-order rule, pyribs's batch rule.
INSERTIONS = ("ordered", "pyribs")

RESERVED_FIELDS = ("index", "objective", "measures", "solution", "threshold")
#: Key of solutions kept beside the Rust store among a batch's extras (not an identifier, so never an extra's name).
_SOLUTION_KEY = " solution"
_F64 = np.dtype(np.float64)
#: How load errors name a saved archive.
_WHERE = "archive state"
#: Archive classes by their state's format tag (filled by ``ArchiveBase.__init_subclass__``).
_FORMATS: dict[str, type] = {}


@dataclass(frozen=True)
class ArchiveStats:
    """Summary of an archive's elites (pyribs's names).

    ``qd_score`` is ``Σ (objective − qd_score_offset)`` when maximising and
    ``Σ (qd_score_offset − objective)`` when minimising; ``norm_qd_score`` is
    ``qd_score / cells``. ``obj_max``, ``obj_min`` and ``obj_mean`` are
    ``None`` for an empty archive.
    """

    num_elites: int
    coverage: float
    qd_score: float
    norm_qd_score: float
    obj_max: float | None
    obj_min: float | None
    obj_mean: float | None


def _locked(method):
    """Run ``method`` holding the archive's lock."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        with self._lock:
            return method(self, *args, **kwargs)

    return wrapper


class ArchiveBase:
    """Base of the udqd archives. A subclass sets ``format`` (its state's
    tag), builds ``self._core`` (a ``udqd._core.ArchiveCore``, the Rust
    store and binning) and implements :meth:`index_of`, :attr:`geometry`
    and :meth:`_config_state` / :meth:`_from_config` (its settings as plain
    arrays)."""

    #: Tag of the state; :func:`from_state` dispatches on it.
    format: ClassVar[str] = ""
    #: Fewest genes a solution may have (pyribs's archives allow 0).
    _min_solution_dim: ClassVar[int] = 1

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if cls.__dict__.get("format"):  # a subclass that only changes defaults keeps its parent's tag
            _FORMATS[cls.format] = cls

    @classmethod
    def _parse_solution(cls, solution_dim, solution_dtype, dtype, objective_dtype, measures_dtype):
        """``(solution_dim as given, shape, width, solution dtype, objective
        dtype, measures dtype, width kept in Rust)``, pyribs's rules: an int or
        a shape; ``dtype`` for all three, or each on its own."""
        if isinstance(solution_dim, (tuple, list)):
            shape = tuple(_checks.integer(d, "every entry of solution_dim", minimum=0) for d in solution_dim)
            given = shape
        else:
            given = _checks.integer(solution_dim, "solution_dim", minimum=cls._min_solution_dim)
            shape = (given,)
        width = int(np.prod(shape, dtype=np.int64))
        if isinstance(dtype, dict):
            raise ValueError("dtype must be one dtype; use solution_dtype, objective_dtype and measures_dtype")
        if dtype is not None and any(d is not None for d in (solution_dtype, objective_dtype, measures_dtype)):
            raise ValueError("dtype cannot be used together with solution_dtype, objective_dtype or measures_dtype")
        if dtype is not None:
            solution_dtype = objective_dtype = measures_dtype = dtype
        dts = []
        for name, d in (("solution_dtype", solution_dtype), ("objective_dtype", objective_dtype),
                        ("measures_dtype", measures_dtype)):
            try:
                dts.append(np.dtype(np.float64 if d is None else d))
            except TypeError as exc:
                raise TypeError(f"{name}: {exc}") from None
        sol_dt, obj_dt, meas_dt = dts
        for name, d in (("objective_dtype", obj_dt), ("measures_dtype", meas_dt)):
            if d.kind != "f":
                raise ValueError(f"{name} must be a floating dtype (float32 or float64), got {d}")
        if sol_dt.kind == "V":
            raise TypeError(f"solution_dtype {sol_dt} is not plain data")
        # Float solutions live in the Rust store (as float64, exactly); others
        # (ints, strings, objects) beside it, as the extras do.
        core_width = width if sol_dt.kind == "f" and sol_dt.itemsize <= 8 else 0
        return given, shape, width, sol_dt, obj_dt, meas_dt, core_width

    @staticmethod
    def _parse_soft(learning_rate, threshold_min, minimize: bool):
        """``(learning_rate, threshold_min, soft)`` by pyribs's rules; ``soft``:
        the archive keeps thresholds apart from objectives (a finite
        ``threshold_min``)."""
        tmin = float(threshold_min)
        if np.isnan(tmin):
            raise ValueError("threshold_min must not be NaN")
        soft = np.isfinite(tmin)
        if soft and learning_rate is None:
            raise ValueError("threshold_min was set without learning_rate; threshold_min is CMA-MAE's, "
                             "so set learning_rate as well")
        lr = 1.0 if learning_rate is None else float(learning_rate)
        if not 0.0 <= lr <= 1.0:
            raise ValueError(f"learning_rate must be in [0, 1], got {learning_rate!r}")
        if not soft and lr != 1.0:
            raise ValueError("threshold_min can only be infinite (no bound) when learning_rate is 1.0")
        return lr, tmin, soft

    def _init_store(self, core, solution_dim, measure_dim: int, *, minimize: bool, qd_score_offset,
                    extra_fields, solution=None, learning_rate=None, threshold_min=-np.inf,
                    insertion: str = "ordered", seed=None) -> None:
        """Set the shared attributes. ``solution``: what
        :meth:`_parse_solution` gave (default: ``solution_dim`` float64 genes)."""
        offset = float(qd_score_offset)
        if not np.isfinite(offset):
            raise ValueError(f"qd_score_offset must be finite, got {qd_score_offset!r}")
        if insertion not in INSERTIONS:
            raise ValueError(f"insertion must be one of {INSERTIONS}, got {insertion!r}")
        if solution is None:
            solution = (solution_dim, (solution_dim,), solution_dim, _F64, _F64, _F64, solution_dim)
        (self._solution_dim, self._sol_shape, self._sol_width, self._sol_dtype, self._obj_dtype,
         self._meas_dtype, self._core_width) = solution
        self._learning_rate, self._threshold_min, self._soft = self._parse_soft(learning_rate, threshold_min,
                                                                                 minimize)
        self._insertion = insertion
        self._rng = np.random.default_rng(seed)
        self._lock = threading.RLock()
        self._core = core
        if insertion != "ordered" or self._soft:
            core.set_rule(insertion == "pyribs", self._learning_rate if self._soft else None,
                          self._threshold_min if self._soft else None)
        self._measure_dim = measure_dim
        self._minimize = bool(minimize)
        self._offset = offset
        self._extra_fields = extra_fields
        self._alloc_side_stores()

    def _alloc_side_stores(self) -> None:
        """The per-cell arrays kept in Python: extras, and solutions that
        are not floats."""
        cells = self._core.cells
        self._extras = {n: np.zeros((cells, *shape), dtype=dt) for n, (shape, dt) in self._extra_fields.items()}
        self._solutions = (np.zeros((cells, *self._sol_shape), dtype=self._sol_dtype)
                           if self._core_width != self._sol_width or self._sol_width == 0 and
                           self._sol_dtype != _F64 else None)

    @property
    def _pyribs_like(self) -> bool:
        """Whether ``data`` and ``field_list`` show pyribs's ``threshold``."""
        return self._insertion == "pyribs" or self._soft

    # -- what subclasses provide ------------------------------------------------

    def index_of(self, measures) -> np.ndarray:  # pragma: no cover - interface
        """Cells (int64) of a batch of measures (N, measure_dim)."""
        raise NotImplementedError

    @property
    def geometry(self):  # pragma: no cover - interface
        """Where the cells are: a :class:`~udqd.archives.geometry.CellGeometry`
        (cells, centres, neighbours, outlines), for plots and the app."""
        raise NotImplementedError

    def _config_state(self) -> dict[str, np.ndarray]:  # pragma: no cover - interface
        raise NotImplementedError

    @classmethod
    def _from_config(cls, state: Mapping[str, Any], **overrides) -> "ArchiveBase":  # pragma: no cover
        raise NotImplementedError

    # -- attributes -----------------------------------------------------------

    @property
    def solution_dim(self):
        """Genes of a solution: an int, or the shape given (pyribs)."""
        return self._solution_dim

    @property
    def dtypes(self) -> dict[str, np.dtype]:
        """The dtype of each field (pyribs's ``dtypes``)."""
        d = {"solution": self._sol_dtype, "objective": self._obj_dtype, "measures": self._meas_dtype,
             "threshold": self._obj_dtype}
        d.update({n: dt for n, (_, dt) in self._extra_fields.items()})
        d["index"] = np.dtype(np.int64)
        return d

    @property
    def learning_rate(self) -> float:
        """CMA-MAE's learning rate of the thresholds (1: thresholds are the elites' objectives)."""
        return self._learning_rate

    @property
    def threshold_min(self) -> float:
        """The threshold of an empty cell (``-inf``: none, CMA-ME's archive)."""
        return self._threshold_min

    @property
    def insertion(self) -> str:
        """``"ordered"`` (udqd's in-order batch rule) or ``"pyribs"``."""
        return self._insertion

    @property
    def measure_dim(self) -> int:
        return self._measure_dim

    @property
    def minimize(self) -> bool:
        return self._minimize

    @property
    def qd_score_offset(self) -> float:
        return self._offset

    @property
    def cells(self) -> int:
        return self._core.cells

    @property
    def ranges(self) -> tuple[tuple[float, float], ...]:
        """``(lower, upper)`` of each measure."""
        return self._ranges

    @property
    def lower_bounds(self) -> np.ndarray:
        return np.array([r[0] for r in self._ranges])

    @property
    def upper_bounds(self) -> np.ndarray:
        return np.array([r[1] for r in self._ranges])

    @property
    def interval_size(self) -> np.ndarray:
        """``upper_bounds − lower_bounds``."""
        return self.upper_bounds - self.lower_bounds

    def _ranges_state(self) -> dict[str, np.ndarray]:
        return {"lower_bounds": np.array([r[0] for r in self._ranges], dtype=np.float64),
                "upper_bounds": np.array([r[1] for r in self._ranges], dtype=np.float64)}

    @staticmethod
    def _saved_ranges(state: Mapping[str, Any]) -> tuple[tuple[float, float], ...]:
        lower = _state_vector(state, "lower_bounds", "fiu").astype(np.float64)
        upper = _state_vector(state, "upper_bounds", "fiu").astype(np.float64)
        if len(lower) != len(upper):
            raise ValueError(f"{_WHERE}: lower_bounds and upper_bounds must have one entry per measure")
        return tuple(zip(lower.tolist(), upper.tolist()))

    @staticmethod
    def _parse_ranges(ranges) -> tuple[tuple[float, float], ...]:
        try:
            return tuple((float(lo), float(hi)) for lo, hi in ranges)
        except (TypeError, ValueError):
            raise ValueError(f"ranges must be a sequence of (lower, upper) pairs, got {ranges!r}") from None

    @property
    def extra_fields(self) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
        return dict(self._extra_fields)

    @property
    def field_list(self) -> list[str]:
        thr = ["threshold"] if self._pyribs_like else []
        return ["index", "objective", "measures", "solution", *thr, *self._extra_fields]

    @property
    def empty(self) -> bool:
        return len(self) == 0

    @_locked
    def __len__(self) -> int:
        return len(self._core)

    # -- writing --------------------------------------------------------------

    def _extras_for(self, n: int, extras: dict[str, Any]) -> dict[str, np.ndarray]:
        fields = self._extra_fields
        if extras.keys() != fields.keys():
            missing = [k for k in fields if k not in extras]
            unknown = [k for k in extras if k not in fields]
            parts = []
            if missing:
                parts.append(f"missing {missing}")
            if unknown:
                parts.append(f"unknown {unknown}")
            raise ValueError(f"add() needs exactly the extra fields {list(fields)}: " + ", ".join(parts))
        out = {}
        for name, (shape, dtype) in fields.items():
            a = np.asarray(extras[name])
            if a.dtype != dtype:
                if a.dtype == object:
                    raise TypeError(f"{name} must hold {dtype} values, got objects")
                try:
                    a = a.astype(dtype, casting="same_kind")
                except TypeError:
                    raise TypeError(f"{name} must hold {dtype} values, got dtype {a.dtype}") from None
            if a.shape != (n, *shape):
                raise ValueError(f"{name} must have shape {(n, *shape)} (one row per solution), got {a.shape}")
            out[name] = a
        return out

    def _solution_in(self, solution, n: int | None = None):
        """``(Rust's (N, core width) float64 solutions, the batch as stored
        beside Rust or None)``."""
        if self._sol_dtype == _F64 and self._sol_shape == (self._sol_width,):
            return _checks.float2(solution, "solution", self._sol_width), None
        if self._core_width:
            try:
                a = np.asarray(solution, dtype=self._sol_dtype)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"solution must be an array of numbers: {exc}") from None
        else:
            a = np.asarray(solution, dtype=self._sol_dtype)
        if a.ndim < 1 or a.shape[1:] != self._sol_shape:
            if not (a.shape == (0,) and n in (None, 0)):
                raise ValueError(f"solution must have shape (N, *{self._sol_shape}), got {a.shape}")
            a = np.empty((0, *self._sol_shape), dtype=self._sol_dtype)
        flat = np.ascontiguousarray(a.reshape(a.shape[0], self._sol_width), dtype=np.float64) \
            if self._core_width else np.empty((a.shape[0], 0))
        return flat, (a if self._solutions is not None else None)

    def _floats_in(self, x, name: str, dtype: np.dtype, width: int | None):
        """A batch of objectives (``width`` None) or measures as float64,
        rounded first to the archive's ``dtype`` (as pyribs stores them)."""
        a = _checks.float1(x, name) if width is None else _checks.float2(x, name, width)
        if dtype != _F64:
            a = a.astype(dtype).astype(np.float64)
        return a

    @_locked
    def add(self, solution, objective, measures, **extras) -> dict[str, np.ndarray]:
        """Inserts a batch (udqd's in-order rule, or pyribs's with
        ``insertion="pyribs"``).

        Args:
            solution: ``(N, *solution_dim)`` array.
            objective: (N,) array.
            measures: (N, measure_dim) array.
            **extras: one (N, *shape) array per declared extra field.

        Returns:
            ``{"status": int32 (N,), "value": (N,), "index": int64 (N,)}``:
            status 0 (not added), 1 (improved an elite) or 2 (filled an empty
            cell) (:class:`AddStatus`); value, pyribs's improvement: how far
            the objective beats (> 0) or misses the threshold it met (the
            elite's objective, or for an empty cell 0, or ``threshold_min``
            in a soft archive); the row's cell. With the in-order rule both
            are relative to the archive when that row went in; with
            pyribs's, to the archive before the batch.

        Raises:
            ValueError: wrong widths or row counts, NaN or inf in solution,
                objective or measures, missing or unknown extras. A batch that
                raises leaves the archive unchanged.
        """
        o = self._floats_in(objective, "objective", self._obj_dtype, None)
        s, side = self._solution_in(solution, o.shape[0])
        m = self._floats_in(measures, "measures", self._meas_dtype, self._measure_dim)
        if not self._extra_fields and extras:
            raise ValueError(f"this archive has no extra fields; got {sorted(extras)}")
        ex = self._extras_for(o.shape[0], extras) if self._extra_fields else {}
        if side is not None:
            if side.shape[0] != o.shape[0]:
                raise ValueError(f"solution has {side.shape[0]} rows but objective has {o.shape[0]}")
            ex = dict(ex, **{_SOLUTION_KEY: side})
        status, index, kept, value = self._core.add(s, o, m)
        self._store_kept(index, kept, ex)
        if self._obj_dtype != _F64:
            value = value.astype(self._obj_dtype)
        return {"status": status, "value": value, "index": index}

    def add_single(self, solution, objective, measures, **extras) -> dict[str, Any]:
        """Inserts one solution (pyribs's ``add_single``): :meth:`add` of a
        batch of one. Returns ``{"status", "value", "index"}`` as scalars."""
        obj = np.asarray(objective)
        if obj.ndim != 0:
            raise ValueError(f"objective must be a scalar, got shape {obj.shape}")
        sol = np.asarray(solution, dtype=None if self._solutions is None else self._sol_dtype)
        if sol.shape != self._sol_shape:
            raise ValueError(f"solution must have shape {self._sol_shape}, got {sol.shape}")
        meas = np.asarray(measures)
        if meas.shape != (self._measure_dim,):
            raise ValueError(f"measures must have shape ({self._measure_dim},), got {meas.shape}")
        info = self.add(sol[None], obj[None], meas[None], **{k: np.asarray(v)[None] for k, v in extras.items()})
        return {"status": info["status"][0], "value": info["value"][0], "index": int(info["index"][0])}

    def takes_store_batches(self, extra_fields) -> bool:
        """Whether Rust code may insert rows carrying ``extra_fields``
        straight into this archive's store (:meth:`add_with`): the store
        then holds the whole of each row but its extras, which must be
        exactly this archive's. False where the archive keeps more beside the
        store (solutions that are not one row of float64 genes) or rounds
        what it stores (float32 objectives or measures): such rows go
        through :meth:`add`."""
        return (self._solutions is None and self._sol_shape == (self._sol_width,) and self._sol_dtype == _F64
                and self._obj_dtype == _F64 and self._meas_dtype == _F64
                and dict(self._extra_fields) == dict(extra_fields))

    @_locked
    def add_with(self, fill: Callable[[Any], tuple]) -> Any:
        """Lets Rust code read and fill the archive in one call (udqd's
        generation selects parents and inserts the valid children there).

        ``fill(store)`` is called once, with the archive's lock held, with
        the archive's Rust store (the ``udqd._core`` archive that
        ``udqd._core.Generation.step`` takes). It returns ``(inserted,
        result)``: ``inserted`` is None when it inserted nothing, else
        ``(index, kept, extras)``: each offered row's cell (N,), the rows the
        store kept (int indices or a bool mask), and the rows' extras, one
        (N, *shape) array per extra field of the archive. The archive records
        the kept rows' extras; ``add_with`` returns ``result``.

        Only for archives whose :meth:`takes_store_batches` is True for
        those extras.

        Raises:
            ValueError, TypeError: ``fill`` inserted into an archive that
                does not take store batches, or gave extras that are not the
                archive's fields, shapes or dtypes. The rows are then in the
                store with zeroed extras: check :meth:`takes_store_batches`
                first.
        """
        inserted, result = fill(self._core)
        if inserted is not None:
            index, kept, extras = inserted
            index = np.asarray(index)
            kept = np.asarray(kept)
            try:
                if not self.takes_store_batches(self._extra_fields):
                    raise ValueError("this archive keeps solutions or rounded values beside its store: insert "
                                     "with add() (see takes_store_batches)")
                ex = self._extras_for(index.shape[0], extras) if self._extra_fields or extras else {}
            except (TypeError, ValueError):
                if kept.size:  # the store has these rows: no stale extras of the elites they replaced
                    for a in self._extras.values():
                        a[index[kept]] = 0
                raise
            self._store_kept(index, kept, ex)
        return result

    def _store_kept(self, index, kept, extras) -> None:
        """After the Rust store took a batch: keep the extras of its ``kept``
        rows. Call with the lock held."""
        if kept.size:
            cells = index[kept]
            for name, a in extras.items():
                (self._solutions if name == _SOLUTION_KEY else self._extras[name])[cells] = a[kept]

    @_locked
    def clear(self) -> None:
        """Removes every elite."""
        self._core.clear()

    @_locked
    def replace_contents(self, data: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """Clears the archive and adds ``data`` (a ``data("dict")``-like mapping).

        Returns the add() result. On bad data the archive is left unchanged.
        """
        s, o, m, ex = self._unpack(data)
        snapshot = self.state()
        self._core.clear()
        try:
            return self.add(s, o, m, **ex)
        except Exception:
            self._restore(snapshot)
            raise

    def _unpack(self, data: Mapping[str, Any]):
        for k in ("solution", "objective", "measures"):
            if k not in data:
                raise ValueError(f"data must have a {k!r} entry")
        extras = {n: data[n] for n in self._extra_fields if n in data}
        return data["solution"], data["objective"], data["measures"], extras

    @_locked
    def rescore(self, fn: Callable[[np.ndarray, dict], Any]) -> dict[str, np.ndarray]:
        """Recomputes every elite's objective and lets the elites compete again.

        ``fn(solutions (K, D), data_dict) -> new objective (K,)``, where
        ``data_dict`` is ``data("dict")``. The archive is cleared and the
        elites re-added (in cell order) with the new objective and unchanged
        measures. Returns the add() result. If ``fn`` fails or returns a bad
        objective, the archive is unchanged.
        """
        d = self.data("dict")
        k = d["index"].shape[0]
        new = fn(d["solution"].copy(), d)
        new = _checks.float_array(new, "rescore's objective", ndim=1)
        if new.shape[0] != k:
            raise ValueError(f"rescore's function must return {k} objectives (one per elite), got {new.shape[0]}")
        self._core.clear()
        return self.add(d["solution"], new, d["measures"], **{n: d[n] for n in self._extra_fields})

    # -- reading --------------------------------------------------------------

    @_locked
    def occupied_indices(self) -> np.ndarray:
        """Filled cells, ascending (int64)."""
        return self._core.occupied_indices()

    def _dict(self, index, obj, meas, sol, threshold: bool | None = None) -> dict[str, np.ndarray]:
        """The elites of cells ``index`` as a dict, in the archive's dtypes
        and shapes (``threshold``: include pyribs's field; default: as
        :attr:`field_list` says)."""
        if self._solutions is not None:
            sol = self._solutions[index]
        else:
            if self._sol_shape != (self._sol_width,):
                sol = sol.reshape(sol.shape[0], *self._sol_shape)
            if self._sol_dtype != _F64:
                sol = sol.astype(self._sol_dtype)
        if self._obj_dtype != _F64:
            obj = obj.astype(self._obj_dtype)
        if self._meas_dtype != _F64:
            meas = meas.astype(self._meas_dtype)
        d = {"index": index, "objective": obj, "measures": meas, "solution": sol}
        if self._pyribs_like if threshold is None else threshold:
            thr = self._core.thresholds(index)
            d["threshold"] = thr.astype(self._obj_dtype) if self._obj_dtype != _F64 else thr
        for name, store in self._extras.items():
            d[name] = store[index]
        return d

    @_locked
    def data(self, *args, **kwargs):
        """The elites, ordered by cell (pyribs's ``data``).

        Args:
            fields: ``None`` for all of :attr:`field_list`, a list of names
                for those (in that order), or one name for that field's
                array alone (with ``"dict"`` and ``"tuple"``).
            return_type: ``"dict"`` for ``{"index": (K,), "objective": (K,),
                "measures": (K, M), "solution": (K, *solution_dim), <extra>:
                (K, *shape)}``; ``"tuple"`` for the same arrays as a tuple in
                ``fields`` order; or ``"pandas"`` for a DataFrame (pyribs's
                ``ArchiveDataFrame`` where pyribs is installed) with columns
                ``index, objective, measures_0.., solution_0..`` and each extra
                as ``<name>`` (scalar) or ``<name>_0..`` (flattened, C order).

        The signature is ``data(fields=None, return_type="dict")``;
        ``data("dict", fields)`` and ``data("pandas", fields)`` (the return
        type first, as udqd's archives took it) still work: those names are
        not fields.
        """
        rt = ("dict", "tuple", "pandas")
        unknown_kw = set(kwargs) - {"fields", "return_type"}
        if unknown_kw or len(args) > 2:
            raise TypeError(f"data() takes fields and return_type, got {len(args)} positional and {sorted(kwargs)}")
        if args and isinstance(args[0], str) and args[0] in ("dict", "pandas"):  # the older order
            return_type = args[0]
            if len(args) > 1 and "fields" in kwargs:
                raise TypeError("data() got two values for fields")
            fields = args[1] if len(args) > 1 else kwargs.get("fields")
            if "return_type" in kwargs:
                raise TypeError("data() got two values for return_type")
        else:
            names = ("fields", "return_type")
            given = dict(zip(names, args))
            for k, v in kwargs.items():
                if k in given:
                    raise TypeError(f"data() got two values for {k}")
                given[k] = v
            fields, return_type = given.get("fields"), given.get("return_type", "dict")
        if return_type not in ("dict", "tuple", "pandas"):
            raise ValueError(f'return_type must be "dict", "tuple" or "pandas", got {return_type!r}')
        index, (obj, meas, sol) = self._core.data()
        single = isinstance(fields, str)
        names = None if fields is None else [fields] if single else list(fields)
        d = self._dict(index, obj, meas, sol, threshold=None if names is None or not self._pyribs_like
                       and "threshold" not in names else True)
        if names is not None:
            unknown = [f for f in names if f not in d]
            if unknown:
                hint = (" (the return_type goes second: data(fields, return_type))"
                        if any(f in rt for f in unknown) else "")
                raise ValueError(f"unknown fields {unknown}; the archive has {list(d)}{hint}")
            d = {f: d[f] for f in names}
        if return_type == "dict":
            return d[fields] if single else d
        if return_type == "tuple":
            return d[fields] if single else tuple(d.values())
        cols: dict[str, np.ndarray] = {}
        for name, a in d.items():
            if a.ndim == 1:
                cols[name] = a
            else:
                flat = a.reshape(a.shape[0], int(np.prod(a.shape[1:])))
                for i in range(flat.shape[1]):
                    cols[f"{name}_{i}"] = flat[:, i]
        try:
            from ribs.archives import ArchiveDataFrame as frame
        except ImportError:  # pyribs is optional
            from pandas import DataFrame as frame
        return frame(cols)

    @_locked
    def retrieve(self, measures) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The elites of the cells of a batch of measures (pyribs's
        ``retrieve``): ``(occupied bool (N,), data)``, ``data`` as
        :meth:`data` with, for rows whose cell is empty, index −1, NaN in
        float fields, 0 in integer ones and None in object ones."""
        m = self._floats_in(measures, "measures", self._meas_dtype, self._measure_dim)
        cells = self.index_of(m)
        occupied = np.isin(cells, self._core.occupied_indices())
        d = self._dict(cells[occupied], *self._core.gather(np.ascontiguousarray(cells[occupied])))
        out = {}
        for name, a in d.items():
            full = np.empty((len(cells), *a.shape[1:]), dtype=a.dtype)
            full[occupied] = a
            fill = (None if a.dtype == object else -1 if name == "index" else 0 if a.dtype.kind in "iub"
                    else np.nan if a.dtype.kind in "fc" else "")
            full[~occupied] = fill
            out[name] = full
        return occupied, out

    def retrieve_single(self, measures) -> tuple[bool, dict[str, Any]]:
        """:meth:`retrieve` of one measure vector: ``(occupied, elite)``."""
        m = np.asarray(measures)
        if m.shape != (self._measure_dim,):
            raise ValueError(f"measures must have shape ({self._measure_dim},), got {m.shape}")
        occ, d = self.retrieve(m[None])
        return bool(occ[0]), {k: v[0] for k, v in d.items()}

    def index_of_single(self, measures) -> int:
        """The cell of one measure vector (pyribs's ``index_of_single``)."""
        m = np.asarray(measures)
        if m.shape != (self._measure_dim,):
            raise ValueError(f"measures must have shape ({self._measure_dim},), got {m.shape}")
        return int(self.index_of(m[None])[0])

    @property
    @_locked
    def best_elite(self) -> dict[str, Any] | None:
        """The elite with the best objective (the first cell on ties), or
        None for an empty archive (pyribs's ``best_elite``)."""
        index, (obj, meas, sol) = self._core.data()
        if index.shape[0] == 0:
            return None
        k = int(np.argmin(obj) if self._minimize else np.argmax(obj))
        d = self._dict(index[k:k + 1], obj[k:k + 1], meas[k:k + 1], sol[k:k + 1])
        return {n: v[0] for n, v in d.items()}

    @property
    @_locked
    def stats(self) -> ArchiveStats:
        """:class:`ArchiveStats` of the elites now in the archive."""
        s = self._core.stats(self._offset)
        return ArchiveStats(num_elites=s.num_elites, coverage=s.coverage, qd_score=s.qd_score,
                            norm_qd_score=s.qd_score / self.cells, obj_max=s.obj_max, obj_min=s.obj_min,
                            obj_mean=s.obj_mean)

    def _sample_cells(self, n: int, rng, replace: bool) -> np.ndarray:
        occ = self._core.occupied_indices()
        if occ.shape[0] == 0:
            raise EmptyArchiveError("cannot sample elites from an empty archive")
        if rng is None:
            rng = self._rng
        elif not isinstance(rng, np.random.Generator):
            rng = np.random.default_rng(rng)
        if replace:
            return occ[rng.integers(0, occ.shape[0], n)]
        if n > occ.shape[0]:
            raise ValueError(f"cannot draw {n} distinct elites from {occ.shape[0]} (replace=False)")
        return occ[rng.choice(occ.shape[0], size=n, replace=False)]

    @_locked
    def sample_elites(self, n: int, rng=None, replace: bool = True) -> dict[str, np.ndarray]:
        """``n`` elites drawn uniformly (with replacement unless ``replace``
        is False), as ``data("dict")``.

        The draw is ``rng.integers(0, len(self), n)`` over the occupied cells in
        index order, so it is fixed by the state of ``rng`` (a
        ``numpy.random.Generator``; an int seeds a new one; None, as pyribs's
        emitters call it, uses the archive's own generator, seeded by the
        archive's ``seed``). An empty archive raises
        :class:`EmptyArchiveError` (a ``ValueError`` and an ``IndexError``).
        """
        cells = self._sample_cells(n, rng, replace)
        return self._dict(cells, *self._core.gather(cells))

    @_locked
    def sample_solutions(self, n: int, rng) -> np.ndarray:
        """The ``solution`` of :meth:`sample_elites` (same draw, same
        ``rng`` use) without building the rest of the elite records."""
        cells = self._sample_cells(n, rng, True)
        if self._solutions is not None or self._sol_shape != (self._sol_width,) or self._sol_dtype != _F64:
            return self._dict(cells, *self._core.gather(cells), threshold=False)["solution"]
        return self._core.solutions(cells)

    def __iter__(self) -> Iterator[dict[str, Any]]:
        d = self.data("dict")
        names = list(d)
        for r in range(d["index"].shape[0]):
            e = {k: d[k][r] for k in names}
            e["index"] = int(e["index"])
            if self._obj_dtype == _F64:
                e["objective"] = float(e["objective"])
            yield e

    # -- saving and restoring ---------------------------------------------------

    @_locked
    def state(self) -> dict[str, np.ndarray]:
        """The whole archive as plain numpy arrays (no objects), for ``np.savez``.

        ``type(a).from_state(a.state())`` (or :func:`udqd.archives.from_state`)
        gives back the same archive, bit for bit.
        """
        if self._sol_dtype == object:
            raise TypeError("an archive of object solutions has no plain-data state (udqd never pickles)")
        index, (obj, meas, sol) = self._core.data()
        d = self._dict(index, obj, meas, sol, threshold=False)
        st: dict[str, np.ndarray] = {"format": np.array(self.format)}
        st.update(self._config_state())
        st.update(
            solution_dim=np.array(self._sol_width, dtype=np.int64),
            minimize=np.array(self._minimize),
            qd_score_offset=np.array(self._offset, dtype=np.float64),
            index=index, objective=obj, measures=meas,
            solution=sol if self._solutions is None and self._sol_shape == (self._sol_width,) else d["solution"],
            extra_names=np.array(list(self._extra_fields), dtype=str),
        )
        st.update(self._common_state())
        if self._soft:
            st["threshold"] = self._core.thresholds(index)
        for name, (shape, dtype) in self._extra_fields.items():
            st[f"extra_shape__{name}"] = np.array(shape, dtype=np.int64)
            st[f"extra_dtype__{name}"] = np.array(dtype.str)
            st[f"extra__{name}"] = d[name]
        return st

    def _common_state(self) -> dict[str, np.ndarray]:
        """The pyribs settings that differ from udqd's defaults (so that the
        state of an archive without them is as it always was)."""
        st: dict[str, np.ndarray] = {}
        if self._sol_shape != (self._sol_width,):
            st["solution_shape"] = np.array(self._sol_shape, dtype=np.int64)
        for key, dt in (("solution_dtype", self._sol_dtype), ("objective_dtype", self._obj_dtype),
                        ("measures_dtype", self._meas_dtype)):
            if dt != _F64:
                st[key] = np.array(dt.str)
        if self._insertion != "ordered":
            st["insertion"] = np.array(self._insertion)
        if self._soft:
            st["learning_rate"] = np.array(self._learning_rate)
            st["threshold_min"] = np.array(self._threshold_min)
        return st

    @staticmethod
    def _common_kwargs(state: Mapping[str, Any], where: str) -> dict[str, Any]:
        """Constructor arguments from :meth:`_common_state`'s entries."""
        kw: dict[str, Any] = {}
        for key in ("solution_dtype", "objective_dtype", "measures_dtype"):
            if key in state:
                name = _checks.state_str(state, key, where)
                try:
                    kw[key] = np.dtype(name)
                except TypeError:
                    raise ValueError(f"{where}: {key} {name!r} is not a dtype") from None
                if kw[key].kind not in "iufb":
                    raise ValueError(f"{where}: {key} must be a numeric dtype, got {name!r}")
        if "insertion" in state:
            kw["insertion"] = _checks.state_str(state, "insertion", where)
        if "learning_rate" in state or "threshold_min" in state:
            kw["learning_rate"] = _checks.state_float(state, "learning_rate", where)
            kw["threshold_min"] = _checks.state_float(state, "threshold_min", where)
        return kw

    @staticmethod
    def _saved_solution_dim(state: Mapping[str, Any], where: str):
        if "solution_shape" in state:
            return tuple(int(x) for x in _state_vector(state, "solution_shape", "iu"))
        return _checks.state_int(state, "solution_dim", where, minimum=0)

    def __reduce__(self):
        # pickle / copy.deepcopy / Dask transport go through the plain state
        return (from_state, (self.state(),))

    @staticmethod
    def _saved_extra_fields(state: Mapping[str, Any]) -> dict:
        fields = {}
        for n in (str(x) for x in _state_vector(state, "extra_names", "U")):
            shape = _state_vector(state, f"extra_shape__{n}", "iu")
            dtype = _checks.state_str(state, f"extra_dtype__{n}", _WHERE)
            try:
                fields[n] = (tuple(int(s) for s in shape), np.dtype(dtype))
            except TypeError:
                raise ValueError(f"{_WHERE}: extra_dtype__{n} {dtype!r} is not a dtype") from None
        return fields

    @classmethod
    def from_state(cls, state: Mapping[str, Any]) -> "ArchiveBase":
        """The archive saved by :meth:`state` (a dict or an opened ``.npz``).
        On :class:`ArchiveBase` the state's ``format`` picks the class; on a
        subclass the state must be of that class."""
        if "format" not in state:
            raise StateError("not an archive state: no 'format' entry")
        fmt = _checks.state_str(state, "format", _WHERE)
        target = _FORMATS.get(fmt)
        if target is not None and cls is not ArchiveBase and issubclass(cls, target):
            target = cls
        if target is None or (cls is not ArchiveBase and not issubclass(target, cls)):
            want = cls.format or ", ".join(sorted(_FORMATS))
            raise StateError(f"not a {cls.__name__} state: format {fmt!r}, expected {want!r}")
        try:
            a = target._from_config(state, extra_fields=cls._saved_extra_fields(state))
        except KeyError as exc:
            raise StateError(f"{target.__name__} state is missing the entry {exc}") from None
        except TypeError as exc:
            raise StateError(f"{_WHERE}: {exc}") from None
        try:
            a._restore(state)
        except TypeError as exc:
            raise StateError(f"{_WHERE}: {exc}") from None
        return a

    def copy_empty(self, extra_fields=None) -> "ArchiveBase":
        """An empty archive with the same settings (cells, ranges, direction,
        offset, ...) and ``extra_fields`` (default: this archive's)."""
        fields = self._extra_fields if extra_fields is None else extra_fields
        st = dict(self._config_state(), solution_dim=np.array(self._sol_width),
                  minimize=np.array(self._minimize), qd_score_offset=np.array(self._offset),
                  **self._common_state())
        return type(self)._from_config(st, extra_fields=fields)

    def _restore(self, state: Mapping[str, Any]) -> None:
        for key in ("index", "objective", "measures", "solution"):
            if key not in state:
                raise ValueError(f"{_WHERE} is missing the entry {key!r}")
        index = np.asarray(state["index"])
        if index.ndim != 1 or index.dtype.kind not in "iu":
            # A float index (say 3.7) would be truncated to another cell.
            raise ValueError(f"{_WHERE}: index must be a 1-D integer array, got {index.dtype} {index.shape}")
        index = np.ascontiguousarray(index, dtype=np.int64)
        k = index.shape[0]
        obj = _checks.float_array(state["objective"], "objective", ndim=1)
        meas = np.ascontiguousarray(
            _checks.float_array(state["measures"], "measures", ndim=2, width=self._measure_dim))
        side = None
        if self._solutions is not None:
            side = np.asarray(state["solution"])
            if side.shape != (k, *self._sol_shape) or not np.can_cast(side.dtype, self._sol_dtype, "same_kind"):
                raise ValueError(f"{_WHERE}: solution must be {self._sol_dtype} of shape {(k, *self._sol_shape)}, "
                                 f"got {side.dtype} {side.shape}")
            sol = np.empty((k, 0))
        else:
            raw = np.asarray(state["solution"])
            if self._sol_shape != (self._sol_width,) and raw.shape == (k, *self._sol_shape):
                raw = raw.reshape(k, self._sol_width)
            sol = np.ascontiguousarray(_checks.float_array(raw, "solution", ndim=2, width=self._sol_width))
        thr = None
        if self._soft and "threshold" in state:
            thr = _checks.float_array(state["threshold"], "threshold", ndim=1)
            if thr.shape != (k,):
                raise ValueError(f"{_WHERE}: threshold must have one entry per elite ({k}), got {thr.shape}")
        extras = {}
        for name, (shape, dtype) in self._extra_fields.items():
            key = f"extra__{name}"
            if key not in state:
                raise StateError(f"archive state is missing the entry {key!r}")
            e = np.asarray(state[key])
            if e.shape != (k, *shape):
                raise ValueError(f"{key} must have shape {(k, *shape)}, got {e.shape}")
            if e.dtype != dtype and not np.can_cast(e.dtype, dtype, casting="same_kind"):
                raise ValueError(f"{key} must hold {dtype} values, got {e.dtype}")
            extras[name] = e.astype(dtype, copy=False)
        with self._lock:
            # Rust refuses elites whose measures do not bin to their cell.
            self._core.restore(index, obj, meas, sol)
            if thr is not None:
                self._core.set_thresholds(index, thr)
            if side is not None:
                self._solutions[index] = side
            for name, e in extras.items():
                self._extras[name][index] = e

    @classmethod
    def from_data(cls, *args, data: Mapping[str, Any] | None = None, extra_fields=None, **kwargs) -> "ArchiveBase":
        """A new archive (``cls(*args, **kwargs)``) filled by adding ``data``
        (``data("dict")``-like). Without ``extra_fields``, every entry of
        ``data`` other than the reserved fields becomes an extra field with its
        array's dtype and row shape."""
        if data is None:
            if not args:
                raise TypeError("from_data needs the data")
            *args, data = args
        if extra_fields is None:
            extra_fields = {}
            for k, v in data.items():
                if k not in RESERVED_FIELDS:
                    v = np.asarray(v)
                    if v.ndim < 1:
                        raise ValueError(f"data[{k!r}] must have one row per solution")
                    extra_fields[k] = (v.shape[1:], v.dtype)
        a = cls(*args, extra_fields=extra_fields, **kwargs)
        s, o, m, ex = a._unpack(data)
        a.add(s, o, m, **ex)
        return a


def _state_vector(state: Mapping[str, Any], key: str, kinds: str) -> np.ndarray:
    """A 1-D entry of a saved archive state whose dtype kind is one of ``kinds``."""
    try:
        v = np.asarray(state[key])
    except KeyError:
        raise ValueError(f"{_WHERE} is missing the entry {key!r}") from None
    if v.ndim != 1 or v.dtype.kind not in kinds:
        raise ValueError(f"{_WHERE}: {key!r} must be a 1-D array of {kinds!r} values, got {v.dtype} {v.shape}")
    return v


def from_state(state: Mapping[str, Any]) -> ArchiveBase:
    """Any udqd archive from its :meth:`~ArchiveBase.state`; the state's
    ``format`` tag picks the class."""
    return ArchiveBase.from_state(state)
