"""T̂'s fit for large archives: hyperparameters from a well-spread subsample,
then one exact posterior solve on every elite (docs/model-scale.md).

The exact fit (:meth:`udqd.udhm.ProjectionModel.fit` with
``method="exact"``) maximises the marginal likelihood of all m elites, an
O(m³) factorisation at each of the search's ~70 steps, for each of the two
coordinates: 125 s at 3 282 elites, about an hour at 10 000. Here

1. the search runs on ``size`` elites drawn uniformly
   (:func:`random_subsample`), with the exact fit's kernel, start
   and bounds (the start's length scale is the mean pairwise distance of
   *all* elites, :func:`mean_pairwise_distance`);
2. with those hyperparameters held fixed, α = (K + σ_n² I)⁻¹ (y − ȳ) is
   solved on all m elites (:func:`posterior_weights`): one Cholesky
   factorisation per coordinate, the kernel matrix built block by block in
   place, so the m × m matrix being factorised is the only one held.

The prediction is then the GP posterior mean on every elite, exactly as the
exact fit's, only the hyperparameters come from the subsample.

Hand-written where a library would hold more than one m × m matrix:
scipy's ``pdist``/``squareform`` and scikit-learn's kernels make the
distance matrix, then the kernel matrix, then scikit-learn's regressor a
copy for its Cholesky factor (about 2.4 GB at 10 000 elites).

The two coordinates are solved on two threads. scipy's LAPACK wrappers
hold the GIL while they run, so two factorisations through them take
turns (16 s at 10 000 elites instead of 8); :func:`_lapack` calls the same
LAPACK routines (scipy's own, ``scipy.linalg.cython_lapack``) through
ctypes, which releases the GIL, so the two run at once, each on one BLAS
thread: the same bits as scipy's wrapper, and the same for any thread
count (with two BLAS threads the factor's last bits change).
"""

from __future__ import annotations

import ctypes
import functools
import math

import numpy as np
from scipy.linalg import lapack
from scipy.spatial.distance import cdist

_SQRT3 = math.sqrt(3.0)
#: Rows per block when a pairwise quantity is built (a block of 1024 × m
#: doubles: 80 MB at m = 10 000).
_BLOCK = 1024


def random_subsample(m: int, size: int, seed: int = 0) -> np.ndarray:
    """Indices (``size``,), sorted, of ``size`` distinct rows of ``m`` drawn
    uniformly (NumPy's generator seeded with ``seed``: the same subset for
    the same seed). Uniform, not spread out: the subsample keeps the
    archive's density, which is what the likelihood's length scale and
    noise are fit to (a farthest-point subsample, which favours sparse
    regions and the archive's edge, gave 15 % longer length scales and a
    7 times larger noise on a 3 294-elite archive; docs/model-scale.md)."""
    m, size = int(m), int(size)
    if not 1 <= size <= m:
        raise ValueError(f"subsample size must be between 1 and {m}, got {size}")
    return np.sort(np.random.default_rng(int(seed)).choice(m, size, replace=False)).astype(np.int64)


def mean_pairwise_distance(x: np.ndarray) -> float:
    """Mean Euclidean distance over all pairs of rows, block by block (the
    same number as :func:`udqd.udhm.mean_pairwise_distance` to rounding,
    without its m(m−1)/2 vector: 400 MB at 10 000 rows)."""
    x = np.asarray(x, dtype=float)
    m = x.shape[0]
    if m < 2:
        raise ValueError("need at least 2 genomes for a pairwise distance")
    total = 0.0
    for lo in range(0, m, _BLOCK):
        hi = min(lo + _BLOCK, m)
        d = cdist(x[lo:hi], x[lo:])
        # Pairs (i, j) with j > i only: within the block, the upper triangle.
        total += float(np.triu(d[:, : hi - lo], k=1).sum()) + float(d[:, hi - lo:].sum())
    return total / (m * (m - 1) / 2)


def kernel_matrix(x: np.ndarray, signal_variance: float, length_scale: float, diagonal: float) -> np.ndarray:
    """c · Matérn_{3/2}(‖xᵢ − xⱼ‖ / l) + diagonal · I as one (m, m) array,
    filled block by block (the only m × m array made)."""
    m = x.shape[0]
    k = np.empty((m, m))
    s = _SQRT3 / float(length_scale)
    for lo in range(0, m, _BLOCK):
        hi = min(lo + _BLOCK, m)
        r = cdist(x[lo:hi], x)
        r *= s
        e = np.exp(-r)
        r += 1.0
        r *= e
        r *= signal_variance
        k[lo:hi] = r
    k[np.diag_indices(m)] += diagonal
    return k


@functools.lru_cache(maxsize=None)
def _lapack(name: str):
    """scipy's LAPACK routine ``name`` (``dpotrf`` or ``dpotri``: arguments
    uplo, n, a, lda, info) as a ctypes function, which releases the GIL
    while it runs."""
    from scipy.linalg import cython_lapack

    capsule = cython_lapack.__pyx_capi__[name]
    get_name = ctypes.pythonapi.PyCapsule_GetName
    get_name.restype, get_name.argtypes = ctypes.c_char_p, [ctypes.py_object]
    get_pointer = ctypes.pythonapi.PyCapsule_GetPointer
    get_pointer.restype, get_pointer.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
    pointer = get_pointer(capsule, get_name(capsule))
    int_p = ctypes.POINTER(ctypes.c_int)
    return ctypes.CFUNCTYPE(None, ctypes.c_char_p, int_p, ctypes.c_void_p, int_p, int_p)(pointer)


def _in_place(name: str, k: np.ndarray) -> None:
    """LAPACK ``name`` on the lower triangle of the Fortran-ordered matrix
    whose buffer is the C-ordered symmetric ``k`` (so k's upper triangle in
    C order), in place, without holding the GIL."""
    if not (k.flags.c_contiguous and k.dtype == np.float64 and k.ndim == 2 and k.shape[0] == k.shape[1]):
        raise ValueError("expected a square, C-contiguous float64 matrix")
    try:
        routine = _lapack(name)
    except (AttributeError, KeyError, ValueError):  # a scipy without the capsule: its wrapper, holding the GIL
        routine = None
    if routine is None:
        if name == "dpotrf":
            _, code = lapack.dpotrf(k.T, lower=1, clean=0, overwrite_a=1)
        else:
            _, code = lapack.dpotri(k.T, lower=1, overwrite_c=1)
    else:
        n, info = ctypes.c_int(k.shape[0]), ctypes.c_int(0)
        routine(b"L", ctypes.byref(n), k.ctypes.data, ctypes.byref(n), ctypes.byref(info))
        code = info.value
    if code != 0:
        what = "not positive definite" if name == "dpotrf" else "singular"
        raise np.linalg.LinAlgError(f"the kernel matrix is {what} ({name} info {code})")


def posterior_weights(x: np.ndarray, y: np.ndarray, signal_variance: float, length_scale: float,
                      noise: float, jitter: float) -> np.ndarray:
    """α = (K + (noise + jitter) I)⁻¹ y for the Matérn 3/2 kernel with the
    given hyperparameters: one Cholesky factorisation (LAPACK ``dpotrf``,
    in place) and its triangular solves (``dpotrs``)."""
    k = kernel_matrix(x, signal_variance, length_scale, noise + jitter)
    # K is symmetric, so its C-ordered buffer read as Fortran order is K
    # itself: LAPACK factorises it in place, no copy.
    _in_place("dpotrf", k)
    a, info = lapack.dpotrs(k.T, np.asarray(y, dtype=float), lower=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"the posterior solve failed (dpotrs info {info})")
    return np.asarray(a).reshape(-1)


def inverse_diagonal(x: np.ndarray, signal_variance: float, length_scale: float, diagonal: float) -> np.ndarray:
    """diag((K + diagonal · I)⁻¹) from one Cholesky factorisation and
    LAPACK's inverse from it (``dpotri``), both in place."""
    k = kernel_matrix(x, signal_variance, length_scale, diagonal)
    _in_place("dpotrf", k)
    _in_place("dpotri", k)
    return np.diag(k).copy()
