"""The similarity map: t-SNE of the elites (genomes, or behaviour
descriptors) to 2-D (paper §3, docs/design.md §6 step 1), and new elites
placed on a map that already exists."""

from __future__ import annotations

from typing import Optional

import numpy as np

from .._checks import float_array
from ..tasks.base import DEFAULT_SETTINGS as _PAPER

__all__ = ["available_cores", "place_on_map", "project"]


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity where the
    system reports one, else the machine's count), at most
    ``OMP_NUM_THREADS`` where that is set: Dask's workers set it to 1, so
    that workers sharing a machine do not each start a thread per core."""
    import os

    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    try:
        cap = int(os.environ.get("OMP_NUM_THREADS", ""))
    except ValueError:
        cap = 0
    return max(1, min(cores, cap) if cap > 0 else cores)


def _threads(n_jobs) -> int:
    """``n_jobs`` checked; ``None`` is :func:`available_cores`."""
    if n_jobs is None:
        return available_cores()
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, (int, np.integer)) or n_jobs < 1:
        raise ValueError(f"n_jobs must be an integer >= 1, got {n_jobs!r}")
    return int(n_jobs)


def project(genomes, *, perplexity: float = _PAPER.perplexity, seed: int = 0, method: str = "auto", n_jobs: Optional[int] = None) -> np.ndarray:
    """t-SNE of ``genomes`` (m, n) to 2-D; returns (m, 2) float64.

    ``method``: ``"opentsne"`` (openTSNE's ``TSNE``, PCA initialisation,
    exact nearest neighbours, Barnes–Hut gradients at every size: openTSNE
    would switch to FFT-interpolated ones at 10 000 points, which took
    67 s against 28 s for Barnes–Hut at 9 999 path-planning elites on two
    threads, and 6 times as long at 3 294; docs/model-scale.md),
    ``"sklearn"`` (scikit-learn's ``TSNE``, Barnes–Hut, PCA initialisation) or
    ``"auto"`` = ``"opentsne"``, chosen by measurement (docs/design.md §6,
    "Measurements").

    ``n_jobs``: threads, by default every core this process may run on
    (:func:`available_cores`). The map does not depend on it: the
    neighbours are exact (openTSNE's own default switches to approximate
    ones, Annoy, from 1 000 points, and Annoy's index depends on the thread
    count) and openTSNE's Barnes–Hut gradient is the same sum on any number
    of threads, so ``n_jobs`` 1 and 2 give bit-identical maps (tested, and
    measured at 3 294 and 9 999 elites). Exact neighbours cost little
    beside the gradient descent: t-SNE of 9 999 path-planning elites took
    45 s on one thread and 28 s on two (docs/model-scale.md).
    Same ``seed``, same result. BLAS and OpenMP threads are bounded by
    ``n_jobs`` as well (threadpoolctl).

    Small archives: t-SNE needs perplexity < (m − 1)/3 to have 3·perplexity
    neighbours per point, so for m < 3·perplexity + 1 the perplexity is
    reduced to (m − 1)/3. Below 4 points there is nothing to embed and a
    ``ValueError`` is raised.
    """
    x = float_array(genomes, "genomes", ndim=2)
    m = x.shape[0]
    if m < 4:
        raise ValueError(f"t-SNE needs at least 4 genomes, got {m}")
    perplexity = float(perplexity)
    if not (np.isfinite(perplexity) and perplexity > 0):
        raise ValueError(f"perplexity must be a finite positive number, got {perplexity!r}")
    if m < 3 * perplexity + 1:
        perplexity = (m - 1) / 3.0
    seed = int(seed)
    if method == "auto":
        method = "opentsne"
    n_jobs = _threads(n_jobs)
    if method not in ("opentsne", "sklearn"):
        raise ValueError(f"method must be 'auto', 'opentsne' or 'sklearn', got {method!r}")
    from threadpoolctl import threadpool_limits

    # BLAS (PCA initialisation) and scikit-learn's OpenMP Barnes-Hut threads
    # are not bounded by n_jobs; threadpool_limits bounds them.
    with threadpool_limits(n_jobs):
        if method == "opentsne":
            import openTSNE

            emb = openTSNE.TSNE(n_components=2, perplexity=perplexity, random_state=seed, n_jobs=n_jobs,
                                neighbors="exact", negative_gradient_method="bh", verbose=False).fit(x)
        else:
            from sklearn.manifold import TSNE

            emb = TSNE(n_components=2, perplexity=perplexity, random_state=seed, init="pca", n_jobs=n_jobs).fit_transform(x)
    return np.ascontiguousarray(np.asarray(emb, dtype=np.float64))


def place_on_map(points, reference_points, reference_coords, *, seed: int = 0, n_jobs: Optional[int] = None) -> np.ndarray:
    """Place new ``points`` (k, n) on an existing similarity map: the map's
    own points ``reference_points`` (m, n) at ``reference_coords`` (m, 2)
    stay where they are, and each new point is put where t-SNE's forces
    between it and the map's points settle it (openTSNE's
    ``TSNEEmbedding.transform``: start at the median of its 25 nearest map
    points' coordinates, then 250 steps of gradient descent against the
    fixed map at perplexity 5; new points do not attract each other).
    Returns (k, 2) float64 in the map's coordinates.

    This keeps a map stable across illuminations: the elites already on
    it keep their places, the new ones appear among their nearest
    neighbours, and nothing is re-embedded. ``reference_points`` are what
    the map was made from (genomes, or behaviour descriptors), with the
    same width as ``points``. Same ``seed``, same result; ``n_jobs``:
    threads (openTSNE's), every available core by default as for
    :func:`project`.
    """
    ref = float_array(reference_points, "reference_points", ndim=2, allow_empty=False)
    m, n = ref.shape
    coords = float_array(reference_coords, "reference_coords", ndim=2, width=2)
    if coords.shape[0] != m:
        raise ValueError(f"reference_coords has {coords.shape[0]} rows but reference_points has {m}")
    if m < 4:
        raise ValueError(f"a map needs at least 4 points to place new ones on, got {m}")
    x = float_array(points, "points", ndim=2, width=n)
    n_jobs = _threads(n_jobs)
    if not len(x):
        return np.zeros((0, 2))
    import openTSNE
    from threadpoolctl import threadpool_limits

    # openTSNE's placement defaults (perplexity 5 over 3·5 neighbours,
    # 25 for the start), fewer on a map too small for them.
    perplexity = min(5.0, (m - 1) / 3.0)
    k = min(25, m)
    with threadpool_limits(n_jobs):
        # The map's own affinities only index its points for the new
        # points' neighbours: their perplexity does not move the map.
        aff = openTSNE.affinity.PerplexityBasedNN(ref, perplexity=perplexity, method="exact", n_jobs=n_jobs,
                                                  random_state=int(seed), verbose=False)
        emb = openTSNE.TSNEEmbedding(coords, aff, random_state=int(seed), n_jobs=n_jobs, verbose=False)
        placed = emb.transform(x, perplexity=perplexity, k=k)
    return np.ascontiguousarray(np.asarray(placed, dtype=np.float64))
