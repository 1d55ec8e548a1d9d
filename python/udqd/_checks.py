"""Input checks shared by the public API: clear errors before Rust sees data.

One layer per check: Python checks what data *is* (numbers, dimensions,
widths) where it converts it; the values (finite, in range) are checked once,
by Rust where the data goes to Rust (its messages name the argument, row and
column) and here only for data that stays in Python (``finite=True``)."""

from __future__ import annotations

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
