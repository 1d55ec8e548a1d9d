"""Which BLAS kernels a run's model was computed with.

OpenBLAS (numpy's and scipy's) picks its kernels by CPU, and on another
kernel the selection model's numbers can differ from their first rounding
on, and so can the runs its penalty steers (docs/design.md §6, "Across
machines"). Each run's row records the kernels of the processes that made
it, so a report can say what its model-side numbers were computed with, and
warn when a folder mixes runs made on different kernels.
"""

from __future__ import annotations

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
