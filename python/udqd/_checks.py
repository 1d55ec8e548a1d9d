"""Input checks shared by the public API: clear errors before Rust sees data."""

from __future__ import annotations

import numpy as np


def float_array(x, name: str, *, ndim: int, width: int | None = None, allow_empty: bool = True) -> np.ndarray:
    """``x`` as a C-contiguous float64 array of ``ndim`` dimensions, all finite.

    ``width`` fixes the size of the last axis. Raises ``TypeError`` for data
    that is not numeric and ``ValueError`` for a wrong shape or NaN/inf.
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
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(f"{name} must be finite; found NaN or inf at index {tuple(int(i) for i in bad)}")
    return arr


def positive(x, name: str) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {x!r}") from None
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a finite positive number, got {x!r}")
    return v
