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

Archives are safe to share between threads: every read and write holds the
archive's lock, so concurrent adds run one after the other and a read sees
the archive before or after an add, never half of one.
"""

from __future__ import annotations

import functools
import os
import threading
from dataclasses import dataclass
from typing import Any, Callable, ClassVar, Iterator, Mapping

import numpy as np

from .. import _checks

__all__ = ["ArchiveBase", "ArchiveStats", "IMPROVED", "NEW", "NOT_ADDED", "from_state"]

NOT_ADDED = 0
IMPROVED = 1
NEW = 2

RESERVED_FIELDS = ("index", "objective", "measures", "solution", "threshold")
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


def float2(x, name: str, width: int) -> np.ndarray:
    """``x`` as a C-ordered (N, width) float64 array. C-ordered float64 input
    is passed as is (widths, row counts and finiteness are then checked in
    Rust, with clear messages); anything else is converted and its kind and
    shape checked here (its values in Rust)."""
    if type(x) is np.ndarray and x.dtype == _F64 and x.ndim == 2 and x.flags.c_contiguous:
        return x
    if (isinstance(x, (list, tuple)) and len(x) == 0) or (type(x) is np.ndarray and x.shape == (0,)):
        return np.empty((0, width), dtype=np.float64)  # an empty batch given as []
    return _checks.float_array(x, name, ndim=2, width=width, finite=False)


def float1(x, name: str) -> np.ndarray:
    if type(x) is np.ndarray and x.dtype == _F64 and x.ndim == 1 and x.flags.c_contiguous:
        return x
    return _checks.float_array(x, name, ndim=1, finite=False)


def parse_extra_fields(extra_fields) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """``{name: (shape, dtype)}`` checked: identifiers, not reserved, plain dtypes."""
    out: dict[str, tuple[tuple[int, ...], np.dtype]] = {}
    if extra_fields is None:
        return out
    if not isinstance(extra_fields, Mapping):
        raise TypeError("extra_fields must be a dict name -> (shape, dtype)")
    for name, desc in extra_fields.items():
        if not isinstance(name, str) or not name.isidentifier():
            raise ValueError(f"extra field names must be identifiers, got {name!r}")
        if name in RESERVED_FIELDS:
            raise ValueError(f"{name!r} is reserved; extra_fields may not use {list(RESERVED_FIELDS)}")
        try:
            shape, dtype = desc
        except (TypeError, ValueError):
            raise ValueError(f"extra_fields[{name!r}] must be (shape, dtype), got {desc!r}") from None
        if isinstance(shape, (int, np.integer)):
            shape = (int(shape),)
        try:
            shape = tuple(int(s) for s in shape)
        except TypeError:
            raise ValueError(f"extra_fields[{name!r}]: shape must be a tuple of ints, got {shape!r}") from None
        if any(s < 0 for s in shape):
            raise ValueError(f"extra_fields[{name!r}]: shape must not be negative, got {shape}")
        try:
            dtype = np.dtype(dtype)
        except TypeError as exc:
            raise TypeError(f"extra_fields[{name!r}]: {exc}") from None
        if dtype.kind in "OV":
            raise TypeError(f"extra_fields[{name!r}]: dtype {dtype} is not plain data (no objects or records)")
        out[name] = (shape, dtype)
    return out


def _physical_memory() -> int | None:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):  # not on every platform
        return None


def check_storage(cells: int, solution_dim: int, measure_dim: int, extra_fields: dict, what: str = "dims") -> None:
    """Refuse, before anything is allocated, an archive whose per-cell
    storage cannot fit in this machine's memory (the store is dense: one slot
    per cell; untouched slots cost no physical memory, but they must fit):
    ``ValueError`` for an impossible number of cells, ``MemoryError`` naming
    the size otherwise."""
    if cells > 2**62:
        raise ValueError(f"{what} give {cells} cells; at most 2**62 are possible")
    per_cell = 8 * (1 + measure_dim + solution_dim) + 17  # objective, measures, solution, flags, scratch
    per_cell += sum(int(np.prod(shape, dtype=np.int64)) * dt.itemsize for shape, dt in extra_fields.values())
    need = cells * per_cell
    mem = _physical_memory()
    if mem is not None and need > mem:
        raise MemoryError(
            f"an archive of {cells} cells x {per_cell} bytes would need {need / 1e9:.1f} GB, "
            f"more than this machine's {mem / 1e9:.1f} GB of memory; use fewer cells")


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
    store and binning) and implements :meth:`index_of` and
    :meth:`_config_state` / :meth:`_from_config` (its settings as plain
    arrays)."""

    #: Tag of the state; :func:`from_state` dispatches on it.
    format: ClassVar[str] = ""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if cls.format:
            _FORMATS[cls.format] = cls

    def _init_store(self, core, solution_dim: int, measure_dim: int, *, minimize: bool, qd_score_offset,
                    extra_fields) -> None:
        """Set the shared attributes."""
        offset = float(qd_score_offset)
        if not np.isfinite(offset):
            raise ValueError(f"qd_score_offset must be finite, got {qd_score_offset!r}")
        self._lock = threading.RLock()
        self._core = core
        self._solution_dim = solution_dim
        self._measure_dim = measure_dim
        self._minimize = bool(minimize)
        self._offset = offset
        self._extra_fields = extra_fields
        cells = core.cells
        self._extras = {n: np.zeros((cells, *shape), dtype=dt) for n, (shape, dt) in extra_fields.items()}

    # -- what subclasses provide ------------------------------------------------

    def index_of(self, measures) -> np.ndarray:  # pragma: no cover - interface
        """Cells (int64) of a batch of measures (N, measure_dim)."""
        raise NotImplementedError

    def _config_state(self) -> dict[str, np.ndarray]:  # pragma: no cover - interface
        raise NotImplementedError

    @classmethod
    def _from_config(cls, state: Mapping[str, Any], **overrides) -> "ArchiveBase":  # pragma: no cover
        raise NotImplementedError

    # -- attributes -----------------------------------------------------------

    @property
    def solution_dim(self) -> int:
        return self._solution_dim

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
        return ["index", "objective", "measures", "solution", *self._extra_fields]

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

    @_locked
    def add(self, solution, objective, measures, **extras) -> dict[str, np.ndarray]:
        """Inserts a batch in row order.

        Args:
            solution: (N, solution_dim) array.
            objective: (N,) array.
            measures: (N, measure_dim) array.
            **extras: one (N, *shape) array per declared extra field.

        Returns:
            ``{"status": int32 (N,), "index": int64 (N,)}``: status 0 (not
            added), 1 (improved an elite) or 2 (filled an empty cell), each
            relative to the archive when that row went in, and the row's cell.

        Raises:
            ValueError: wrong widths or row counts, NaN or inf in solution,
                objective or measures, missing or unknown extras. A batch that
                raises leaves the archive unchanged.
        """
        s = float2(solution, "solution", self._solution_dim)
        o = float1(objective, "objective")
        m = float2(measures, "measures", self._measure_dim)
        if not self._extra_fields and extras:
            raise ValueError(f"this archive has no extra fields; got {sorted(extras)}")
        ex = self._extras_for(o.shape[0], extras) if self._extra_fields else {}
        status, index, kept = self._core.add(s, o, m)
        self._store_kept(index, kept, ex)
        return {"status": status, "index": index}

    def _store_kept(self, index, kept, extras) -> None:
        """After the Rust store took a batch: keep the extras of its ``kept``
        rows. Call with the lock held."""
        if kept.size:
            cells = index[kept]
            for name, a in extras.items():
                self._extras[name][cells] = a[kept]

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

    def _dict(self, index, obj, meas, sol) -> dict[str, np.ndarray]:
        d = {"index": index, "objective": obj, "measures": meas, "solution": sol}
        for name, store in self._extras.items():
            d[name] = store[index]
        return d

    @_locked
    def data(self, return_type: str = "dict", fields=None):
        """The elites, ordered by cell.

        Args:
            return_type: ``"dict"`` for ``{"index": (K,), "objective": (K,),
                "measures": (K, M), "solution": (K, D), <extra>: (K, *shape)}``,
                or ``"pandas"`` for a DataFrame with columns ``index,
                objective, measures_0.., solution_0..`` and each extra as
                ``<name>`` (scalar) or ``<name>_0..`` (flattened, C order).
            fields: ``None`` for all fields, a list of names for those (in
                that order), or one name: with ``"dict"`` that field's array
                alone.
        """
        if return_type not in ("dict", "pandas"):
            raise ValueError(f'return_type must be "dict" or "pandas", got {return_type!r}')
        index, (obj, meas, sol) = self._core.data()
        d = self._dict(index, obj, meas, sol)
        single = isinstance(fields, str)
        if fields is not None:
            names = [fields] if single else list(fields)
            unknown = [f for f in names if f not in d]
            if unknown:
                raise ValueError(f"unknown fields {unknown}; the archive has {list(d)}")
            d = {f: d[f] for f in names}
        if return_type == "dict":
            return d[fields] if single else d
        import pandas as pd

        cols: dict[str, np.ndarray] = {}
        for name, a in d.items():
            if a.ndim == 1:
                cols[name] = a
            else:
                flat = a.reshape(a.shape[0], int(np.prod(a.shape[1:])))
                for i in range(flat.shape[1]):
                    cols[f"{name}_{i}"] = flat[:, i]
        return pd.DataFrame(cols)

    @property
    @_locked
    def stats(self) -> ArchiveStats:
        """:class:`ArchiveStats` of the elites now in the archive."""
        n, cov, qd, omax, omin, omean = self._core.stats(self._offset)
        return ArchiveStats(num_elites=n, coverage=cov, qd_score=qd, norm_qd_score=qd / self.cells,
                            obj_max=omax, obj_min=omin, obj_mean=omean)

    @_locked
    def sample_elites(self, n: int, rng) -> dict[str, np.ndarray]:
        """``n`` elites drawn uniformly with replacement, as ``data("dict")``.

        The draw is ``rng.integers(0, len(self), n)`` over the occupied cells in
        index order, so it is fixed by the state of ``rng`` (a
        ``numpy.random.Generator``; an int or None seeds a new one).
        """
        occ = self._core.occupied_indices()
        if occ.shape[0] == 0:
            raise ValueError("cannot sample elites from an empty archive")
        if not isinstance(rng, np.random.Generator):
            rng = np.random.default_rng(rng)
        cells = occ[rng.integers(0, occ.shape[0], n)]
        return self._dict(cells, *self._core.gather(cells))

    @_locked
    def sample_solutions(self, n: int, rng) -> np.ndarray:
        """The ``solution`` of :meth:`sample_elites` (same draw, same
        ``rng`` use) without building the rest of the elite records."""
        occ = self._core.occupied_indices()
        if occ.shape[0] == 0:
            raise ValueError("cannot sample elites from an empty archive")
        if not isinstance(rng, np.random.Generator):
            rng = np.random.default_rng(rng)
        return self._core.solutions(occ[rng.integers(0, occ.shape[0], n)])

    def __iter__(self) -> Iterator[dict[str, Any]]:
        d = self.data("dict")
        names = list(d)
        for r in range(d["index"].shape[0]):
            e = {k: d[k][r] for k in names}
            e["index"] = int(e["index"])
            e["objective"] = float(e["objective"])
            yield e

    # -- saving and restoring ---------------------------------------------------

    @_locked
    def state(self) -> dict[str, np.ndarray]:
        """The whole archive as plain numpy arrays (no objects), for ``np.savez``.

        ``type(a).from_state(a.state())`` (or :func:`udqd.archives.from_state`)
        gives back the same archive, bit for bit.
        """
        index, (obj, meas, sol) = self._core.data()
        d = self._dict(index, obj, meas, sol)
        st: dict[str, np.ndarray] = {"format": np.array(self.format)}
        st.update(self._config_state())
        st.update(
            solution_dim=np.array(self._solution_dim, dtype=np.int64),
            minimize=np.array(self._minimize),
            qd_score_offset=np.array(self._offset, dtype=np.float64),
            index=index, objective=obj, measures=d["measures"], solution=sol,
            extra_names=np.array(list(self._extra_fields), dtype=str),
        )
        for name, (shape, dtype) in self._extra_fields.items():
            st[f"extra_shape__{name}"] = np.array(shape, dtype=np.int64)
            st[f"extra_dtype__{name}"] = np.array(dtype.str)
            st[f"extra__{name}"] = d[name]
        return st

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
            raise ValueError("not an archive state: no 'format' entry")
        fmt = _checks.state_str(state, "format", _WHERE)
        target = _FORMATS.get(fmt)
        if target is None or (cls is not ArchiveBase and not issubclass(target, cls)):
            want = cls.format or ", ".join(sorted(_FORMATS))
            raise ValueError(f"not a {cls.__name__} state: format {fmt!r}, expected {want!r}")
        try:
            a = target._from_config(state, extra_fields=cls._saved_extra_fields(state))
        except KeyError as exc:
            raise ValueError(f"{target.__name__} state is missing the entry {exc}") from None
        except TypeError as exc:
            raise ValueError(f"{_WHERE}: {exc}") from None
        try:
            a._restore(state)
        except TypeError as exc:
            raise ValueError(f"{_WHERE}: {exc}") from None
        return a

    def copy_empty(self, extra_fields=None) -> "ArchiveBase":
        """An empty archive with the same settings (cells, ranges, direction,
        offset, ...) and ``extra_fields`` (default: this archive's)."""
        fields = self._extra_fields if extra_fields is None else extra_fields
        st = dict(self._config_state(), solution_dim=np.array(self._solution_dim),
                  minimize=np.array(self._minimize), qd_score_offset=np.array(self._offset))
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
        sol = np.ascontiguousarray(
            _checks.float_array(state["solution"], "solution", ndim=2, width=self._solution_dim))
        extras = {}
        for name, (shape, dtype) in self._extra_fields.items():
            key = f"extra__{name}"
            if key not in state:
                raise ValueError(f"archive state is missing the entry {key!r}")
            e = np.asarray(state[key])
            if e.shape != (k, *shape):
                raise ValueError(f"{key} must have shape {(k, *shape)}, got {e.shape}")
            if e.dtype != dtype and not np.can_cast(e.dtype, dtype, casting="same_kind"):
                raise ValueError(f"{key} must hold {dtype} values, got {e.dtype}")
            extras[name] = e.astype(dtype, copy=False)
        with self._lock:
            # Rust refuses elites whose measures do not bin to their cell.
            self._core.restore(index, obj, meas, sol)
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
