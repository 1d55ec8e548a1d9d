"""Which BLAS kernels a run's model is computed with.

OpenBLAS (numpy's and scipy's) picks its kernels by CPU, and on another
kernel the selection model's numbers can differ from their first rounding
on, and so can the runs its penalty steers (docs/design.md §6, "Across
machines"). So udqd's local experiment workers run OpenBLAS's AVX2
kernels on every x86-64 CPU that has them (:func:`worker_env`), and each
run's row records the kernels of the processes that made it, so that a
report can say what its model-side numbers were computed with, and warn
when a folder mixes runs made on different kernels.
"""

from __future__ import annotations

import os
import platform

#: The OpenBLAS kernels of the local experiment workers: the AVX2 + FMA ones,
#: which most x86-64 CPUs made since 2013 run (an AMD EPYC picks them itself,
#: an AVX-512 Xeon others), so that two such machines fit the same model.
PINNED = "Haswell"

#: What a row records when it carries no kernels (rows from before udqd
#: recorded them).
NOT_RECORDED = "not recorded"


def kernels() -> str:
    """The BLAS libraries this process has loaded, as
    ``"<library> <version> <kernels>"`` joined by ``"; "`` (for example
    ``"openblas 0.3.30 SkylakeX"``; ``OPENBLAS_CORETYPE`` changes the
    kernels part), or ``"none loaded"``."""
    from threadpoolctl import threadpool_info

    found = set()
    for lib in threadpool_info():
        if lib.get("user_api") == "blas":
            parts = (lib.get("internal_api"), lib.get("version"), lib.get("architecture"))
            found.add(" ".join(str(p) for p in parts if p))
    return join(found) or "none loaded"


def join(values) -> str:
    """One recorded value for several (a run's work ran in several
    processes): each distinct library once, in a fixed order."""
    found = set()
    for v in values:
        if v is None:
            continue
        v = str(v.item() if hasattr(v, "item") else v)
        found.update(p for p in v.split("; ") if p)
    return "; ".join(sorted(found))


def of_rows(df) -> list[str]:
    """The distinct kernels recorded in ``df``'s rows (a ``blas`` column;
    :data:`NOT_RECORDED` for rows without one), in a fixed order."""
    if "blas" not in df:
        return [NOT_RECORDED] if len(df) else []
    return sorted(set(df["blas"].fillna(NOT_RECORDED).astype(str)))


def can_pin() -> bool:
    """Whether this CPU runs the :data:`PINNED` kernels: x86-64 with AVX2
    and FMA (as numpy detected them)."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return False
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as features
    except ImportError:  # numpy < 2
        try:
            from numpy.core._multiarray_umath import __cpu_features__ as features
        except ImportError:
            return False
    return bool(features.get("AVX2") and features.get("FMA3"))


def worker_env(native: bool = False) -> dict:
    """Environment variables for new worker processes (they must be set
    before numpy loads OpenBLAS): ``OPENBLAS_CORETYPE`` = :data:`PINNED`,
    unless ``native`` (OpenBLAS then picks this CPU's own kernels), the
    variable is set already (the user's choice wins), or the CPU cannot run
    those kernels (:func:`can_pin`)."""
    if native or "OPENBLAS_CORETYPE" in os.environ or not can_pin():
        return {}
    return {"OPENBLAS_CORETYPE": PINNED}
