"""The grid archive of MAP-Elites: one elite per cell, stored and inserted in Rust.

Names follow pyribs (``solution``, ``objective``, ``measures``,
``data(return_type="pandas")``, ``stats.coverage``, ``stats.qd_score``), and a
measure value lands in the same cell as in pyribs's ``GridArchive`` (same
epsilon, values outside the ranges go to the edge cells). Two differences in
behaviour, both deliberate:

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

Per-solution extras a task reports (ring exits, escaped, penalty, ...) are
declared with ``extra_fields`` and kept per cell in numpy arrays with their own
dtype and shape.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Iterator, Mapping

import numpy as np

from . import _checks
from ._core import GridArchiveCore

__all__ = ["ArchiveStats", "GridArchive", "NOT_ADDED", "IMPROVED", "NEW"]

NOT_ADDED = 0
IMPROVED = 1
NEW = 2

_RESERVED = ("index", "objective", "measures", "solution", "threshold")
_STATE_FORMAT = "udqd.GridArchive/1"
_F64 = np.dtype(np.float64)
_I64 = np.dtype(np.int64)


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


def _float2(x, name: str, width: int) -> np.ndarray:
    """Fast path for 2-D float64 arrays (width, row counts and finiteness are
    then checked in Rust, with clear messages); the full checks otherwise.
    """
    if type(x) is np.ndarray and x.dtype == _F64 and x.ndim == 2:
        return x
    if (isinstance(x, (list, tuple)) and len(x) == 0) or (type(x) is np.ndarray and x.shape == (0,)):
        return np.empty((0, width), dtype=np.float64)  # an empty batch given as []
    return _checks.float_array(x, name, ndim=2, width=width)


def _float1(x, name: str) -> np.ndarray:
    if type(x) is np.ndarray and x.dtype == _F64 and x.ndim == 1:
        return x
    return _checks.float_array(x, name, ndim=1)


def _parse_extra_fields(extra_fields) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    out: dict[str, tuple[tuple[int, ...], np.dtype]] = {}
    if extra_fields is None:
        return out
    if not isinstance(extra_fields, Mapping):
        raise TypeError("extra_fields must be a dict name -> (shape, dtype)")
    for name, desc in extra_fields.items():
        if not isinstance(name, str) or not name.isidentifier():
            raise ValueError(f"extra field names must be identifiers, got {name!r}")
        if name in _RESERVED:
            raise ValueError(f"{name!r} is reserved; extra_fields may not use {list(_RESERVED)}")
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


class GridArchive:
    """A grid archive over the measure space, one elite per cell.

    Args:
        solution_dim: number of genes of a solution.
        dims: cells along each measure dimension.
        ranges: ``(lower, upper)`` of each measure dimension.
        minimize: lower objectives are better (default: higher is better).
        qd_score_offset: subtracted from (maximising) or subtracted from by
            (minimising) each objective in ``stats.qd_score``.
        extra_fields: per-solution data to keep with each elite,
            ``{name: (shape, dtype)}``, e.g.
            ``{"exits": ((3,), np.int64), "escaped": ((), bool)}``.
        epsilon: pyribs's epsilon in the cell computation.
    """

    def __init__(
        self,
        solution_dim: int,
        dims=(30, 30),
        ranges=((0.0, 1.0), (0.0, 1.0)),
        *,
        minimize: bool = False,
        qd_score_offset: float = 0.0,
        extra_fields=None,
        epsilon: float = 1e-6,
    ) -> None:
        if isinstance(solution_dim, bool) or not isinstance(solution_dim, (int, np.integer)):
            raise TypeError(f"solution_dim must be an int, got {solution_dim!r}")
        try:
            dims_t = tuple(int(d) for d in dims)
        except TypeError:
            raise TypeError(f"dims must be a sequence of ints, got {dims!r}") from None
        if any(d < 1 for d in dims_t):
            raise ValueError(f"every entry of dims must be at least 1, got {dims_t}")
        try:
            ranges_t = tuple((float(lo), float(hi)) for lo, hi in ranges)
        except (TypeError, ValueError):
            raise ValueError(f"ranges must be a sequence of (lower, upper) pairs, got {ranges!r}") from None
        offset = float(qd_score_offset)
        if not np.isfinite(offset):
            raise ValueError(f"qd_score_offset must be finite, got {qd_score_offset!r}")
        if int(solution_dim) < 1:
            raise ValueError(f"solution_dim must be at least 1, got {solution_dim}")
        self._core = GridArchiveCore(int(solution_dim), list(dims_t), list(ranges_t), bool(minimize), float(epsilon))
        self._solution_dim = int(solution_dim)
        self._dims = dims_t
        self._ranges = ranges_t
        self._minimize = bool(minimize)
        self._offset = offset
        self._epsilon = float(epsilon)
        self._extra_fields = _parse_extra_fields(extra_fields)
        cells = self._core.cells
        self._extras = {n: np.zeros((cells, *shape), dtype=dt) for n, (shape, dt) in self._extra_fields.items()}

    # -- attributes -----------------------------------------------------------

    @property
    def solution_dim(self) -> int:
        return self._solution_dim

    @property
    def measure_dim(self) -> int:
        return len(self._dims)

    @property
    def dims(self) -> tuple[int, ...]:
        return self._dims

    @property
    def ranges(self) -> tuple[tuple[float, float], ...]:
        return self._ranges

    @property
    def lower_bounds(self) -> np.ndarray:
        return np.array([r[0] for r in self._ranges])

    @property
    def upper_bounds(self) -> np.ndarray:
        return np.array([r[1] for r in self._ranges])

    @property
    def minimize(self) -> bool:
        return self._minimize

    @property
    def qd_score_offset(self) -> float:
        return self._offset

    @property
    def epsilon(self) -> float:
        return self._epsilon

    @property
    def cells(self) -> int:
        return self._core.cells

    @property
    def extra_fields(self) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
        return dict(self._extra_fields)

    @property
    def field_list(self) -> list[str]:
        return ["index", "objective", "measures", "solution", *self._extra_fields]

    @property
    def empty(self) -> bool:
        return len(self._core) == 0

    def __len__(self) -> int:
        return len(self._core)

    def __repr__(self) -> str:
        kind = "min" if self._minimize else "max"
        return (
            f"GridArchive(solution_dim={self._solution_dim}, dims={self._dims}, ranges={self._ranges}, "
            f"{kind}, {len(self)}/{self.cells} elites)"
        )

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
        s = _float2(solution, "solution", self._solution_dim)
        o = _float1(objective, "objective")
        m = _float2(measures, "measures", len(self._dims))
        if self._extra_fields:
            ex = self._extras_for(o.shape[0], extras)
            status, index, kept = self._core.add(s, o, m)
            if kept.size:
                cells = index[kept]
                for name, a in ex.items():
                    self._extras[name][cells] = a[kept]
        else:
            if extras:
                raise ValueError(f"this archive has no extra fields; got {sorted(extras)}")
            status, index, _ = self._core.add(s, o, m)
        return {"status": status, "index": index}

    def clear(self) -> None:
        """Removes every elite."""
        self._core.clear()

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

    def index_of(self, measures) -> np.ndarray:
        """Cells (int64, row-major over ``dims``) of a batch of measures."""
        m = _float2(measures, "measures", len(self._dims))
        return self._core.index_of(m)

    def occupied_indices(self) -> np.ndarray:
        """Filled cells, ascending (int64)."""
        return self._core.occupied_indices()

    def _dict(self, index, obj, meas, sol) -> dict[str, np.ndarray]:
        d = {"index": index, "objective": obj, "measures": meas, "solution": sol}
        for name, store in self._extras.items():
            d[name] = store[index]
        return d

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
    def stats(self) -> ArchiveStats:
        n, cov, qd, omax, omin, omean = self._core.stats(self._offset)
        return ArchiveStats(
            num_elites=n,
            coverage=cov,
            qd_score=qd,
            norm_qd_score=qd / self.cells,
            obj_max=omax,
            obj_min=omin,
            obj_mean=omean,
        )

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

    def __iter__(self) -> Iterator[dict[str, Any]]:
        d = self.data("dict")
        names = list(d)
        for r in range(d["index"].shape[0]):
            e = {k: d[k][r] for k in names}
            e["index"] = int(e["index"])
            e["objective"] = float(e["objective"])
            yield e

    # -- saving and restoring ---------------------------------------------------

    def state(self) -> dict[str, np.ndarray]:
        """The whole archive as plain numpy arrays (no objects), for ``np.savez``.

        ``GridArchive.from_state(state)`` gives back the same archive, bit for bit.
        """
        index, (obj, meas, sol) = self._core.data()
        st: dict[str, np.ndarray] = {
            "format": np.array(_STATE_FORMAT),
            "solution_dim": np.array(self._solution_dim, dtype=np.int64),
            "dims": np.array(self._dims, dtype=np.int64),
            "lower_bounds": np.array([r[0] for r in self._ranges], dtype=np.float64),
            "upper_bounds": np.array([r[1] for r in self._ranges], dtype=np.float64),
            "minimize": np.array(self._minimize),
            "qd_score_offset": np.array(self._offset, dtype=np.float64),
            "epsilon": np.array(self._epsilon, dtype=np.float64),
            "index": index,
            "objective": obj,
            "measures": meas,
            "solution": sol,
            "extra_names": np.array(list(self._extra_fields), dtype=str),
        }
        for name, (shape, dtype) in self._extra_fields.items():
            st[f"extra_shape__{name}"] = np.array(shape, dtype=np.int64)
            st[f"extra_dtype__{name}"] = np.array(dtype.str)
            st[f"extra__{name}"] = self._extras[name][index]
        return st

    def __reduce__(self):
        # pickle / copy.deepcopy / Dask transport go through the plain state
        return (GridArchive.from_state, (self.state(),))

    @classmethod
    def from_state(cls, state: Mapping[str, Any]) -> "GridArchive":
        """The archive saved by :meth:`state` (a dict or an opened ``.npz``)."""
        try:
            fmt = str(np.asarray(state["format"]))
        except KeyError:
            raise ValueError("not a GridArchive state: no 'format' entry") from None
        if fmt != _STATE_FORMAT:
            raise ValueError(f"not a GridArchive state: format {fmt!r}, expected {_STATE_FORMAT!r}")
        try:
            names = [str(x) for x in np.asarray(state["extra_names"]).reshape(-1)]
            extra_fields = {
                n: (
                    tuple(int(s) for s in np.asarray(state[f"extra_shape__{n}"]).reshape(-1)),
                    np.dtype(str(np.asarray(state[f"extra_dtype__{n}"]))),
                )
                for n in names
            }
            lower = np.asarray(state["lower_bounds"], dtype=np.float64).reshape(-1)
            upper = np.asarray(state["upper_bounds"], dtype=np.float64).reshape(-1)
            a = cls(
                int(np.asarray(state["solution_dim"])),
                tuple(int(d) for d in np.asarray(state["dims"]).reshape(-1)),
                tuple(zip(lower.tolist(), upper.tolist())),
                minimize=bool(np.asarray(state["minimize"])),
                qd_score_offset=float(np.asarray(state["qd_score_offset"])),
                extra_fields=extra_fields,
                epsilon=float(np.asarray(state["epsilon"])),
            )
        except KeyError as exc:
            raise ValueError(f"GridArchive state is missing the entry {exc}") from None
        a._restore(state)
        return a

    def _restore(self, state: Mapping[str, Any]) -> None:
        index = np.ascontiguousarray(state["index"], dtype=np.int64).reshape(-1)
        k = index.shape[0]
        obj = _checks.float_array(state["objective"], "objective", ndim=1)
        meas = _checks.float_array(state["measures"], "measures", ndim=2, width=len(self._dims))
        sol = _checks.float_array(state["solution"], "solution", ndim=2, width=self._solution_dim)
        extras = {}
        for name, (shape, dtype) in self._extra_fields.items():
            key = f"extra__{name}"
            if key not in state:
                raise ValueError(f"GridArchive state is missing the entry {key!r}")
            e = np.asarray(state[key])
            if e.shape != (k, *shape):
                raise ValueError(f"{key} must have shape {(k, *shape)}, got {e.shape}")
            extras[name] = e.astype(dtype, copy=False)
        self._core.restore(index, obj, meas, sol)
        for name, e in extras.items():
            self._extras[name][index] = e

    @classmethod
    def from_data(
        cls,
        solution_dim: int,
        dims,
        ranges,
        data: Mapping[str, Any],
        *,
        minimize: bool = False,
        qd_score_offset: float = 0.0,
        extra_fields=None,
        epsilon: float = 1e-6,
    ) -> "GridArchive":
        """A new archive filled by adding ``data`` (``data("dict")``-like).

        Without ``extra_fields``, every entry of ``data`` other than
        ``index``, ``objective``, ``measures``, ``solution`` and ``threshold``
        becomes an extra field with its array's dtype and row shape.
        """
        if extra_fields is None:
            extra_fields = {}
            for k, v in data.items():
                if k not in _RESERVED:
                    v = np.asarray(v)
                    if v.ndim < 1:
                        raise ValueError(f"data[{k!r}] must have one row per solution")
                    extra_fields[k] = (v.shape[1:], v.dtype)
        a = cls(
            solution_dim,
            dims,
            ranges,
            minimize=minimize,
            qd_score_offset=qd_score_offset,
            extra_fields=extra_fields,
            epsilon=epsilon,
        )
        s, o, m, ex = a._unpack(data)
        a.add(s, o, m, **ex)
        return a
