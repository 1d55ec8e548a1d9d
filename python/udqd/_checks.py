"""Input checks shared by the public API: clear errors before Rust sees data.

One layer per check: Python checks what data *is* (numbers, dimensions,
widths) where it converts it; the values (finite, in range) are checked once,
by Rust where the data goes to Rust (its messages name the argument, row and
column) and here only for data that stays in Python (``finite=True``)."""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np


def float_array(x, name: str, *, ndim: int, width: int | None = None, allow_empty: bool = True,
                finite: bool = True) -> np.ndarray:
    """``x`` as a C-contiguous float64 array of ``ndim`` dimensions.

    ``width`` fixes the size of the last axis. Raises ``TypeError`` for data
    that is not numeric and ``ValueError`` for a wrong shape or, with
    ``finite`` (for data Rust will not check), NaN/inf.
    """
    try:
        arr = np.asarray(x)
    except Exception as exc:  # ragged lists and the like
        raise ValueError(f"{name} must be an array of numbers: {exc}") from None
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise TypeError(f"{name} must hold real numbers, got dtype {arr.dtype}")
    if np.issubdtype(arr.dtype, np.complexfloating):
        raise TypeError(f"{name} must hold real numbers, got complex values")
    if arr.ndim != ndim:
        want = {1: "(N,)", 2: f"(N, {width if width is not None else 'D'})", 3: f"(N, T, {width})"}.get(ndim, f"{ndim}-D")
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if width is not None and arr.shape[-1] != width:
        raise ValueError(f"{name} must have {width} columns (last axis), got shape {arr.shape}")
    if not allow_empty and arr.size == 0:
        raise ValueError(f"{name} must not be empty")
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    if finite and not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(f"{name} must be finite; found NaN or inf at index {tuple(int(i) for i in bad)}")
    return arr


def positive(x, name: str) -> float:
    if isinstance(x, (str, bytes, bool, np.bool_)):
        raise TypeError(f"{name} must be a number, got {type(x).__name__} {x!r}")
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {x!r}") from None
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a finite positive number, got {x!r}")
    return v


def integer(x, name: str, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """``x`` as an int: ``TypeError`` unless it is a Python or numpy integer
    (not a bool, float or string: 2.7 would silently become 2), ``ValueError``
    outside ``[minimum, maximum]``."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, np.integer)):
        raise TypeError(f"{name} must be an int, got {type(x).__name__} {x!r}")
    v = int(x)
    if minimum is not None and v < minimum:
        raise ValueError(f"{name} must be at least {minimum}, got {v}")
    if maximum is not None and v > maximum:
        raise ValueError(f"{name} must be at most {maximum}, got {v}")
    return v


# -- fields of saved state (checkpoints, sessions) -----------------------------
# Saved state is plain data that may have been edited by hand or damaged:
# every field is checked for kind, shape and range as it is read, and every
# problem is a ValueError that names the field.


def _field(state, key: str, where: str) -> np.ndarray:
    try:
        return np.asarray(state[key])
    except KeyError:
        raise ValueError(f"{where} has no {key!r} entry") from None


def state_str(state, key: str, where: str) -> str:
    a = _field(state, key, where)
    if a.shape != () or a.dtype.kind != "U":
        raise ValueError(f"{where}: {key!r} must be a string, got {a.dtype} of shape {a.shape}")
    return str(a)


def state_int(state, key: str, where: str, *, minimum: int | None = 0, maximum: int | None = None) -> int:
    a = _field(state, key, where)
    if a.shape != () or a.dtype.kind not in "iu":
        raise ValueError(f"{where}: {key!r} must be an integer, got {a.dtype} of shape {a.shape}")
    v = int(a)
    if (minimum is not None and v < minimum) or (maximum is not None and v > maximum):
        raise ValueError(f"{where}: {key!r} must be in [{minimum}, {maximum if maximum is not None else '∞'}], got {v}")
    return v


def state_float(state, key: str, where: str, *, minimum: float = -np.inf, maximum: float = np.inf) -> float:
    a = _field(state, key, where)
    if a.shape != () or a.dtype.kind not in "fiu":
        raise ValueError(f"{where}: {key!r} must be a number, got {a.dtype} of shape {a.shape}")
    v = float(a)
    if not (np.isfinite(v) and minimum <= v <= maximum):
        raise ValueError(f"{where}: {key!r} must be a finite number in [{minimum}, {maximum}], got {v}")
    return v


def state_bool(state, key: str, where: str) -> bool:
    a = _field(state, key, where)
    if a.shape != () or a.dtype.kind != "b":
        raise ValueError(f"{where}: {key!r} must be a bool, got {a.dtype} of shape {a.shape}")
    return bool(a)


def state_json(state, key: str, where: str, kind=dict):
    import json

    text = state_str(state, key, where)
    try:
        v = json.loads(text)
    except ValueError as exc:
        raise ValueError(f"{where}: {key!r} is not valid JSON ({exc})") from None
    if not isinstance(v, kind):
        raise ValueError(f"{where}: {key!r} must be a JSON {kind.__name__}, got {type(v).__name__}")
    return v


def json_number(d: dict, key: str, where: str, *, integer_only=False, minimum=-np.inf, maximum=np.inf):
    """``d[key]`` of a JSON object: a finite number (an int with
    ``integer_only``) in ``[minimum, maximum]``."""
    if key not in d:
        raise ValueError(f"{where} has no {key!r}")
    v = d[key]
    ok_type = isinstance(v, int) if integer_only else isinstance(v, (int, float))
    if isinstance(v, bool) or not ok_type:
        raise ValueError(f"{where}: {key!r} must be {'an integer' if integer_only else 'a number'}, got {v!r}")
    if not (np.isfinite(v) and minimum <= v <= maximum):
        raise ValueError(f"{where}: {key!r} must be in [{minimum}, {maximum}], got {v!r}")
    return v


def float2(x, name: str, width: int) -> np.ndarray:
    """``x`` as a C-ordered (N, width) float64 array. C-ordered float64 input
    is passed as is (widths, row counts and finiteness are then checked in
    Rust, with clear messages); anything else is converted and its kind and
    shape checked here (its values in Rust)."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.ndim == 2 and x.flags.c_contiguous:
        return x
    if (isinstance(x, (list, tuple)) and len(x) == 0) or (type(x) is np.ndarray and x.shape == (0,)):
        return np.empty((0, width), dtype=np.float64)  # an empty batch given as []
    return float_array(x, name, ndim=2, width=width, finite=False)


def float1(x, name: str) -> np.ndarray:
    """``x`` as a C-ordered 1-D float64 array (passed as is when it is one;
    its values are checked in Rust)."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.ndim == 1 and x.flags.c_contiguous:
        return x
    return float_array(x, name, ndim=1, finite=False)


def parse_extra_fields(extra_fields, reserved=()) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """An archive's ``extra_fields`` as ``{name: (shape, dtype)}``, checked:
    identifiers, none of the ``reserved`` names, plain dtypes."""
    out: dict[str, tuple[tuple[int, ...], np.dtype]] = {}
    if extra_fields is None:
        return out
    if not isinstance(extra_fields, Mapping):
        raise TypeError("extra_fields must be a dict name -> (shape, dtype)")
    for name, desc in extra_fields.items():
        if not isinstance(name, str) or not name.isidentifier():
            raise ValueError(f"extra field names must be identifiers, got {name!r}")
        if name in reserved:
            raise ValueError(f"{name!r} is reserved; extra_fields may not use {list(reserved)}")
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
