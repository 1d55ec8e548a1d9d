"""The user selection model (UDHM; paper §3, docs/design.md §6).

After a MAP-Elites iteration the archive's genomes are projected to 2-D with
t-SNE (:func:`project`); a projection model T̂ — two GP regressions, genome →
each t-SNE coordinate — is fit to those pairs (:class:`ProjectionModel`); the
user's selection splits the archive into selected S and deselected S̄; and
the drift of any candidate genome x is

    δ_S = min_{s ∈ S} ‖T̂(x) − A'(s)‖,  δ_S̄ = min_{s ∈ S̄} ‖T̂(x) − A'(s)‖,
    d(x) = δ_S / (δ_S + δ_S̄) ∈ [0, 1]            (d = 0.5 when both are 0)

where A'(s) is the t-SNE coordinate of archive member s (:class:`Decision`).
Chained decisions penalise the objective (:func:`penalized_objective`),
with the paper's weight or by the weight-free feasibility rule
(:func:`feasibility_objective`).

A decision models either the genomes (``space="genome"``, the paper) or the
elites' behaviour descriptors (``space="behaviour"``, e.g. the maze tasks'
resampled paths and trajectories, docs/design.md §8): t-SNE, the GPs and the
drift then all work on descriptors, and a candidate is scored by what it does.

Scoring a batch is the hot path (it runs on every child), so the fitted GPs
are exported as plain arrays (training genomes, α, mean, signal variance,
length scale) and the GP mean and nearest-neighbour distances are computed in
Rust (``udqd._core.DriftModel``), one call per batch with the GIL released.
The scikit-learn path (``predict_sklearn`` / ``drift_sklearn``) is kept as the
reference it is tested against.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

import numpy as np

from . import variants
from ._checks import float_array
from ._core import DriftModel
from ._gp_likelihood import lbfgs_optimizer
from .tasks.base import DEFAULT_SETTINGS as _PAPER

__all__ = [
    "VARIANTS",
    "PENALISING_VARIANTS",
    "SPACES",
    "EXACT_FIT_LIMIT",
    "SUBSAMPLE_SIZE",
    "Decision",
    "ProjectionModel",
    "archive_drift",
    "feasibility_objective",
    "lexicographic_objective",
    "mean_pairwise_distance",
    "penalized_objective",
    "place_on_map",
    "project",
]

#: The paper's variants (kept for old callers; :mod:`udqd.variants` defines
#: them and holds the ones registered later, e.g. the weight-free ones).
VARIANTS = variants.PAPER_VARIANTS
#: Variants whose decisions penalise the objective (likewise).
PENALISING_VARIANTS = tuple(v for v in variants.penalising() if v in VARIANTS)
#: What a decision's model is fit on: the genomes (the paper) or the
#: elites' behaviour descriptors (docs/design.md §8).
SPACES = ("genome", "behaviour")
#: Drift below this is feasible for the weight-free rule: nearer the
#: selection than the deselection.
FEASIBLE_DRIFT = 0.5

#: Jitter on the GP kernel matrix's diagonal (scikit-learn's ``alpha``).
_GP_ALPHA = 1e-10

_FORMAT_MODEL = "udqd.projection_model/1"
_FORMAT_DECISION = "udqd.decision/1"


def _check_format(d, expected: str, what: str) -> None:
    """Raise unless the arrays ``d`` carry the format tag ``expected`` (an
    absent tag is taken as the expected one: files from before the tags)."""
    fmt = str(np.asarray(d.get("format", expected)))
    if fmt != expected:
        raise ValueError(f"not {what}: format {fmt!r}, expected {expected!r}")


# --------------------------------------------------------------------------
# 1. Projection
# --------------------------------------------------------------------------


def project(genomes, *, perplexity: float = _PAPER.perplexity, seed: int = 0, method: str = "auto", n_jobs: int = 1) -> np.ndarray:
    """t-SNE of ``genomes`` (m, n) to 2-D; returns (m, 2) float64.

    ``method``: ``"opentsne"`` (openTSNE's ``TSNE``: exact nearest neighbours
    below 1000 points, Barnes–Hut gradients, PCA initialisation),
    ``"sklearn"`` (scikit-learn's ``TSNE``, Barnes–Hut, PCA initialisation) or
    ``"auto"`` = ``"opentsne"``, chosen by measurement (docs/design.md §6,
    "Measurements"). ``n_jobs=1`` by default: on a loaded machine more
    threads were slower; raise it on an idle multi-core machine.

    Same ``seed``, same result: both methods are seeded and deterministic
    (repeat runs bit-identical); openTSNE gave bit-identical embeddings with
    n_jobs 1 and 2 (150 and 60 points tested). BLAS and
    OpenMP threads are bounded by ``n_jobs`` as well (threadpoolctl).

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
    n_jobs = int(n_jobs)
    if n_jobs < 1:
        raise ValueError(f"n_jobs must be >= 1, got {n_jobs}")
    if method not in ("opentsne", "sklearn"):
        raise ValueError(f"method must be 'auto', 'opentsne' or 'sklearn', got {method!r}")
    from threadpoolctl import threadpool_limits

    # BLAS (PCA initialisation) and scikit-learn's OpenMP Barnes-Hut threads
    # are not bounded by n_jobs; threadpool_limits bounds them.
    with threadpool_limits(n_jobs):
        if method == "opentsne":
            import openTSNE

            emb = openTSNE.TSNE(n_components=2, perplexity=perplexity, random_state=seed, n_jobs=n_jobs, verbose=False).fit(x)
        else:
            from sklearn.manifold import TSNE

            emb = TSNE(n_components=2, perplexity=perplexity, random_state=seed, init="pca", n_jobs=n_jobs).fit_transform(x)
    return np.ascontiguousarray(np.asarray(emb, dtype=np.float64))


def place_on_map(points, reference_points, reference_coords, *, seed: int = 0, n_jobs: int = 1) -> np.ndarray:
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
    threads (openTSNE's), 1 by default as for :func:`project`.
    """
    ref = float_array(reference_points, "reference_points", ndim=2, allow_empty=False)
    m, n = ref.shape
    coords = float_array(reference_coords, "reference_coords", ndim=2, width=2)
    if coords.shape[0] != m:
        raise ValueError(f"reference_coords has {coords.shape[0]} rows but reference_points has {m}")
    if m < 4:
        raise ValueError(f"a map needs at least 4 points to place new ones on, got {m}")
    x = float_array(points, "points", ndim=2, width=n)
    n_jobs = int(n_jobs)
    if n_jobs < 1:
        raise ValueError(f"n_jobs must be >= 1, got {n_jobs}")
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


# --------------------------------------------------------------------------
# 2. Projection model T̂
# --------------------------------------------------------------------------


def mean_pairwise_distance(genomes) -> float:
    """Mean Euclidean distance over all pairs of rows (the initial length
    scale of T̂'s kernel)."""
    from scipy.spatial.distance import pdist

    x = float_array(genomes, "genomes", ndim=2)
    if x.shape[0] < 2:
        raise ValueError("need at least 2 genomes for a pairwise distance")
    return float(np.mean(pdist(x)))


#: Up to this many elites T̂ is fit exactly (the paper's fit; every
#: 30 × 30 archive of the paper's experiments has at most 900); above it,
#: by default, hyperparameters come from a subsample (docs/design.md §6,
#: "Large archives").
EXACT_FIT_LIMIT = 1200
#: Elites in the subsample whose marginal likelihood sets the
#: hyperparameters above :data:`EXACT_FIT_LIMIT`.
SUBSAMPLE_SIZE = 1000
#: How T̂ can be fit (:meth:`ProjectionModel.fit`).
FIT_METHODS = ("auto", "exact", "subsample")


def fit_method(m: int, method: str = "auto") -> str:
    """The fit ``method`` resolves to for ``m`` elites: ``"exact"`` or
    ``"subsample"`` (``"auto"``: exact up to :data:`EXACT_FIT_LIMIT`)."""
    if method not in FIT_METHODS:
        raise ValueError(f"method must be one of {FIT_METHODS}, got {method!r}")
    if method == "auto":
        return "exact" if int(m) <= EXACT_FIT_LIMIT else "subsample"
    return method


def _fit_threads(n_jobs) -> int:
    """Threads for the subsample fit: one per coordinate, at most 2."""
    import os

    if n_jobs is None:
        return min(2, os.cpu_count() or 1)
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, (int, np.integer)) or n_jobs < 1:
        raise ValueError(f"n_jobs must be an integer >= 1, got {n_jobs!r}")
    return min(2, int(n_jobs))


def _coordinate_variance(yc: np.ndarray) -> float:
    """The signal variance's start (and the centre of its bounds): the
    coordinate's variance, 1 where it is 0."""
    var = float(np.var(yc))
    return var if var > 0 else 1.0


def _fit_coordinate_gp(x: np.ndarray, yt: np.ndarray, var: float, l0: float, seed: int, sklearn_objective: bool):
    """One coordinate's GP, fit by maximum marginal likelihood on ``x`` →
    the centred targets ``yt`` (kernel, start and bounds: :class:`ProjectionModel`)."""
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel
    from threadpoolctl import threadpool_limits

    kernel = ConstantKernel(var, (1e-4 * var, 1e4 * var)) * Matern(length_scale=l0, length_scale_bounds=(l0 / 100.0, l0 * 100.0), nu=1.5) + WhiteKernel(0.1**2, (1e-6, 10.0 * var + 1.0))
    # The regressor's own search, on the same objective computed
    # with the distances kept (2-3x faster: _gp_likelihood.py).
    optimizer = "fmin_l_bfgs_b" if sklearn_objective else lbfgs_optimizer(x, yt, _GP_ALPHA)
    gp = GaussianProcessRegressor(kernel=kernel, alpha=_GP_ALPHA, optimizer=optimizer, normalize_y=False,
                                  n_restarts_optimizer=0, random_state=seed)
    with threadpool_limits(1):
        gp.fit(x, yt)
    return gp


@contextmanager
def _quiet_bounds():
    """A hyperparameter at its bound is reported by scikit-learn, not an
    error: silenced around the fit (in the calling thread, since the
    warning filters are process-wide and not thread-safe)."""
    import warnings

    from sklearn.exceptions import ConvergenceWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        yield


def _hyperparameters(gp) -> tuple[float, float, float]:
    """(signal variance, length scale, noise variance) of a fitted GP."""
    k = gp.kernel_
    return float(k.k1.k1.constant_value), float(np.asarray(k.k1.k2.length_scale).reshape(-1)[0]), float(k.k2.noise_level)


class ProjectionModel:
    """T̂: genome → 2-D similarity space, two independent GP regressions.

    Each coordinate c has its own GP with kernel

        σ_c² · Matérn_{ν=3/2}(‖x − x'‖ / l_c) + σ_{n,c}² δ(x, x')

    isotropic in the *raw* genome (nothing is standardised), fit by maximum
    marginal likelihood with scikit-learn's ``GaussianProcessRegressor``
    (L-BFGS-B, no restarts; the likelihood it maximises is computed with
    the pairwise distances kept, :mod:`udqd._gp_likelihood`):

    * l_c starts at L0 = mean pairwise Euclidean genome distance, bounds
      (L0/100, 100·L0);
    * σ_c² starts at the variance of the coordinate, bounds (1e-4, 1e4) times it;
    * the noise σ_{n,c}² starts at 0.1² (paper: σ_n = 0.1), bounds
      (1e-6, 10·variance + 1): the lower bound keeps the kernel matrix
      invertible when genomes nearly coincide;
    * the constant mean is the training mean ȳ_c: y is centred before the
      fit and ȳ_c added back to the prediction (``normalize_y`` is off, so
      y is not scaled either).

    The prediction is the posterior mean T̂_c(x) = ȳ_c + Σ_i k_c(x, x_i) α_ci
    with α_c = (K_c + σ_{n,c}² I)⁻¹ (y_c − ȳ_c); :meth:`predict` computes it
    in Rust from the exported numbers, :meth:`predict_sklearn` with the
    fitted scikit-learn models.

    The fit runs with BLAS held to one thread (threadpoolctl): on the loaded
    2-core development machine two OpenBLAS threads made it 6–7 times slower
    and changed the fitted noise in the 8th digit, i.e. the result depended
    on the thread count (timings: docs/design.md §6, "Measurements").

    Attributes: ``training_genomes`` (m, n), ``training_coords`` (m, 2),
    ``length_scales`` (2,), ``signal_variances`` (2,), ``noise`` (2,) (noise
    *variances* σ_n²), ``y_mean`` (2,), ``alpha`` (m, 2).
    """

    def __init__(self, training_genomes, training_coords, alpha, y_mean, signal_variances, length_scales, noise, *, seed: int = 0, gps=None,
                 fit_method: str = "exact", subsample=None):
        self.training_genomes = float_array(training_genomes, "training_genomes", ndim=2, allow_empty=False)
        m = self.training_genomes.shape[0]
        self.training_coords = float_array(training_coords, "training_coords", ndim=2, width=2)
        self.alpha = float_array(alpha, "alpha", ndim=2, width=2)
        if self.training_coords.shape[0] != m or self.alpha.shape[0] != m:
            raise ValueError(f"training_coords and alpha must have {m} rows (one per training genome), got {self.training_coords.shape[0]} and {self.alpha.shape[0]}")
        self.y_mean = float_array(y_mean, "y_mean", ndim=1, width=2)
        self.signal_variances = float_array(signal_variances, "signal_variances", ndim=1, width=2)
        self.length_scales = float_array(length_scales, "length_scales", ndim=1, width=2)
        self.noise = float_array(noise, "noise", ndim=1, width=2)
        self.seed = int(seed)
        if fit_method not in ("exact", "subsample"):
            raise ValueError(f"fit_method must be 'exact' or 'subsample', got {fit_method!r}")
        #: How the hyperparameters were fit: ``"exact"`` (all elites) or
        #: ``"subsample"`` (on :attr:`subsample`, α on all elites).
        self.fit_method = fit_method
        #: The training rows whose likelihood set the hyperparameters
        #: (``"subsample"`` fits; ``None`` for exact ones).
        self.subsample = None
        if fit_method == "subsample":
            if subsample is None:
                raise ValueError("a subsample fit needs the indices of its subsample")
            idx = np.asarray(subsample)
            if idx.ndim != 1 or not len(idx) or not np.issubdtype(idx.dtype, np.integer):
                raise ValueError(f"subsample must be a non-empty 1-D array of row indices, got shape {idx.shape}, dtype {idx.dtype}")
            if idx.min() < 0 or idx.max() >= m or len(np.unique(idx)) != len(idx):
                raise ValueError(f"subsample must hold distinct row indices in [0, {m})")
            self.subsample = np.ascontiguousarray(idx, dtype=np.int64)
        elif subsample is not None:
            raise ValueError("subsample indices belong to subsample fits (fit_method='subsample')")
        self._gps = gps
        self._core = DriftModel(self.training_genomes, self.alpha, self.y_mean, self.signal_variances, self.length_scales)

    # -- fitting -----------------------------------------------------------

    @classmethod
    def fit(cls, genomes, coords, *, seed: int = 0, sklearn_objective: bool = False, method: str = "auto",
            subsample: Optional[int] = None, n_jobs: Optional[int] = None) -> "ProjectionModel":
        """Fit T̂ to ``genomes`` (m, n) → ``coords`` (m, 2).

        ``method``: ``"exact"`` maximises the marginal likelihood of all m
        elites (the paper; O(m³) at each step of the search);
        ``"subsample"`` maximises it on ``subsample`` elites (default
        :data:`SUBSAMPLE_SIZE`) chosen by
        farthest-point sampling, then solves the posterior exactly on all m
        (one Cholesky factorisation per coordinate;
        :mod:`udqd._gp_scalable`); ``"auto"`` (default) is ``"exact"`` up
        to :data:`EXACT_FIT_LIMIT` elites and ``"subsample"`` above
        (docs/design.md §6, "Large archives"). ``subsample`` ≥ m is the
        exact fit.

        ``n_jobs``: threads for the subsample fit, one per coordinate (at
        most 2; default: 2 where the machine has 2 cores). Each thread's
        linear algebra runs on one BLAS thread, so the result is the same
        for any ``n_jobs``. The exact fit runs on one thread.

        ``sklearn_objective=True`` lets scikit-learn compute the likelihood
        its search maximises (2–3 times slower; the reference the default
        is tested and benchmarked against: same optimum to the search's
        tolerance)."""
        x = float_array(genomes, "genomes", ndim=2)
        y = float_array(coords, "coords", ndim=2, width=2)
        m = x.shape[0]
        if y.shape[0] != m:
            raise ValueError(f"genomes has {m} rows but coords has {y.shape[0]}")
        if m < 2:
            raise ValueError(f"need at least 2 genomes to fit the projection model, got {m}")
        method = fit_method(m, method)
        subsample = SUBSAMPLE_SIZE if subsample is None else subsample
        if isinstance(subsample, bool) or not isinstance(subsample, (int, np.integer)) or subsample < 2:
            raise ValueError(f"subsample must be an integer >= 2, got {subsample!r}")
        if method == "subsample" and subsample < m:
            return cls._fit_subsample(x, y, seed=seed, sklearn_objective=sklearn_objective, size=int(subsample),
                                      n_jobs=_fit_threads(n_jobs))
        _fit_threads(n_jobs)  # checked, though the exact fit runs on one thread
        l0 = mean_pairwise_distance(x)
        if not l0 > 0:
            raise ValueError("all genomes are identical: the length scale is undefined")
        gps, alpha, ym, sv, ls, nz = [], np.empty((m, 2)), np.empty(2), np.empty(2), np.empty(2), np.empty(2)
        for c in range(2):
            yc = y[:, c]
            ym[c] = yc.mean()
            with _quiet_bounds():
                gp = _fit_coordinate_gp(x, yc - ym[c], _coordinate_variance(yc), l0, seed, sklearn_objective)
            sv[c], ls[c], nz[c] = _hyperparameters(gp)
            alpha[:, c] = np.asarray(gp.alpha_).reshape(-1)
            gps.append(gp)
        return cls(x, y, alpha, ym, sv, ls, nz, seed=seed, gps=gps)

    @classmethod
    def _fit_subsample(cls, x, y, *, seed, sklearn_objective, size, n_jobs) -> "ProjectionModel":
        """Hyperparameters from ``size`` farthest-point elites (the exact
        fit's kernel, start and bounds, the start's length scale from all
        elites), then α on all of them (:mod:`udqd._gp_scalable`)."""
        from concurrent.futures import ThreadPoolExecutor

        from threadpoolctl import threadpool_limits

        from . import _gp_scalable

        m = x.shape[0]
        l0 = _gp_scalable.mean_pairwise_distance(x)
        if not l0 > 0:
            raise ValueError("all genomes are identical: the length scale is undefined")
        idx = _gp_scalable.farthest_point_subsample(x, size)
        ym = np.array([y[:, c].mean() for c in range(2)])

        def one(c: int):
            yc = y[:, c] - ym[c]
            gp = _fit_coordinate_gp(x[idx], yc[idx], _coordinate_variance(y[:, c]), l0, seed, sklearn_objective)
            h = _hyperparameters(gp)
            return h, _gp_scalable.posterior_weights(x, yc, h[0], h[1], h[2], _GP_ALPHA)

        with threadpool_limits(1), _quiet_bounds():  # one BLAS thread per coordinate: the same bits for any n_jobs
            if n_jobs > 1:
                with ThreadPoolExecutor(max_workers=2) as pool:
                    out = list(pool.map(one, range(2)))
            else:
                out = [one(c) for c in range(2)]
        (h0, a0), (h1, a1) = out
        sv, ls, nz = (np.array([h0[i], h1[i]]) for i in range(3))
        return cls(x, y, np.column_stack([a0, a1]), ym, sv, ls, nz, seed=seed, fit_method="subsample", subsample=idx)

    # -- prediction --------------------------------------------------------

    @property
    def dim(self) -> int:
        return self.training_genomes.shape[1]

    def _solutions(self, solutions) -> np.ndarray:
        return float_array(solutions, "solutions", ndim=2, width=self.dim)

    def predict(self, genomes) -> np.ndarray:
        """T̂ of each row of ``genomes`` (k, n) → (k, 2), computed in Rust."""
        return self._core.predict(self._solutions(genomes))

    def _sklearn_models(self):
        """The fitted scikit-learn GPs; for a model restored from arrays they
        are rebuilt with the stored hyperparameters held fixed."""
        if self._gps is None:
            from sklearn.gaussian_process import GaussianProcessRegressor
            from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

            gps = []
            for c in range(2):
                kernel = ConstantKernel(self.signal_variances[c], "fixed") * Matern(length_scale=self.length_scales[c], length_scale_bounds="fixed", nu=1.5) + WhiteKernel(self.noise[c], "fixed")
                gp = GaussianProcessRegressor(kernel=kernel, alpha=_GP_ALPHA, optimizer=None, normalize_y=False)
                gp.fit(self.training_genomes, self.training_coords[:, c] - self.y_mean[c])
                gps.append(gp)
            self._gps = gps
        return self._gps

    def leave_one_out(self) -> np.ndarray:
        """T̂ of each training point as if it had been left out of the fit
        (m, 2): the GP's leave-one-out mean μ₋ᵢ = yᵢ − [K⁻¹(y − ȳ)]ᵢ / [K⁻¹]ᵢᵢ
        (Rasmussen & Williams 2006, eq. 5.12), with the fitted
        hyperparameters; one Cholesky factorisation per coordinate. Above
        :data:`EXACT_FIT_LIMIT` elites K⁻¹ is inverted in place and
        K⁻¹(y − ȳ) is the stored α, so the kernel matrix is the only m × m
        array held."""
        from scipy.linalg import cho_factor, cho_solve
        from sklearn.gaussian_process.kernels import Matern
        from threadpoolctl import threadpool_limits

        x, m = self.training_genomes, self.training_genomes.shape[0]
        out = np.empty((m, 2))
        if m > EXACT_FIT_LIMIT:
            from ._gp_scalable import inverse_diagonal

            with threadpool_limits(1):
                for c in range(2):
                    diag = inverse_diagonal(x, self.signal_variances[c], self.length_scales[c], self.noise[c] + _GP_ALPHA)
                    out[:, c] = self.training_coords[:, c] - self.alpha[:, c] / diag
            return out
        with threadpool_limits(1):  # as the fit: the result must not depend on the thread count
            for c in range(2):
                k = self.signal_variances[c] * Matern(length_scale=self.length_scales[c], nu=1.5)(x)
                k[np.diag_indices(m)] += self.noise[c] + _GP_ALPHA  # + scikit-learn's jitter (alpha)
                inv = cho_solve(cho_factor(k, lower=True), np.eye(m))
                y = self.training_coords[:, c]
                out[:, c] = y - inv @ (y - self.y_mean[c]) / np.diag(inv)
        return out

    def predict_sklearn(self, genomes) -> np.ndarray:
        """T̂ via scikit-learn's ``predict`` (the reference for :meth:`predict`)."""
        x = self._solutions(genomes)
        gps = self._sklearn_models()
        return np.column_stack([gps[c].predict(x) + self.y_mean[c] for c in range(2)])

    # -- plain-array export ------------------------------------------------

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Everything needed to predict, as plain arrays (``np.savez`` with
        ``allow_pickle=False`` safe)."""
        return {
            "format": np.array(_FORMAT_MODEL),
            "training_genomes": self.training_genomes.copy(),
            "training_coords": self.training_coords.copy(),
            "alpha": self.alpha.copy(),
            "y_mean": self.y_mean.copy(),
            "signal_variances": self.signal_variances.copy(),
            "length_scales": self.length_scales.copy(),
            "noise": self.noise.copy(),
            "seed": np.array(self.seed),
            # An exact fit's arrays are those of the files from before
            # subsample fits; a subsample fit says so.
            **({"fit_method": np.array(self.fit_method), "subsample": self.subsample.copy()}
               if self.fit_method == "subsample" else {}),
        }

    @classmethod
    def from_arrays(cls, d) -> "ProjectionModel":
        """Inverse of :meth:`to_arrays`; predicts identically, without a refit."""
        _check_format(d, _FORMAT_MODEL, "a projection model")
        try:
            fit = str(np.asarray(d["fit_method"])) if "fit_method" in d.keys() else "exact"
            sub = d["subsample"] if "subsample" in d.keys() else None
            return cls(d["training_genomes"], d["training_coords"], d["alpha"], d["y_mean"], d["signal_variances"], d["length_scales"], d["noise"], seed=int(np.asarray(d.get("seed", 0))),
                       fit_method=fit, subsample=sub)
        except KeyError as exc:
            raise ValueError(f"projection model arrays lack {exc.args[0]!r}") from None

    def __repr__(self) -> str:
        m, n = self.training_genomes.shape
        fit = "" if self.fit_method == "exact" else f", fit_method='subsample' ({len(self.subsample)} elites)"
        return f"ProjectionModel(m={m}, n={n}, length_scales={self.length_scales.round(4).tolist()}, noise={self.noise.round(6).tolist()}{fit})"


# --------------------------------------------------------------------------
# 3. Decision
# --------------------------------------------------------------------------


def _mask(selected, m: int) -> np.ndarray:
    s = np.asarray(selected)
    if s.ndim != 1 or s.shape[0] != m:
        raise ValueError(f"selected must be a boolean mask of shape ({m},), got shape {s.shape}")
    if s.dtype != bool:
        if not np.issubdtype(s.dtype, np.number) or not np.all((s == 0) | (s == 1)):
            raise TypeError(f"selected must be a boolean mask, got dtype {s.dtype}")
        s = s.astype(bool)
    n_sel = int(s.sum())
    if n_sel == 0:
        raise ValueError("the selection is empty: drift is undefined without a selected member")
    if n_sel == m:
        raise ValueError("the selection holds every member: drift is undefined without a deselected member")
    return np.ascontiguousarray(s)


@dataclass(eq=False)
class Decision:
    """One user decision: the projection model T̂ of the archive at the time,
    the archive members' t-SNE coordinates, their genomes and the selection.

    ``variant`` is how the loop uses it: ``"udhm"`` and ``"combined"``
    penalise the objective (:func:`penalized_objective`), ``"seeding"`` and
    ``"combined"`` seed the next archive with the selected members,
    ``"none"`` does neither (drift can still be measured). ``active = False``
    retracts the decision. Treat the arrays as read-only.

    Drift of a candidate x (:meth:`drift`) is computed on T̂(x), for every x,
    archive members included: the paper's model replaces t-SNE by T̂ so that
    a decision scores any genome the same way, and a child identical to its
    parent gets its parent's score. A member's drift is therefore 0 (selected)
    or 1 (deselected) only up to the GP's residual at that member — close when
    the selection is a coherent region of the map, not exact.
    ``drift(x, exact_members=True)`` uses the stored t-SNE coordinate for rows
    that equal an archive member exactly, which makes those 0 and 1 exactly.

    ``space="behaviour"``: the map and T̂ were made from the members'
    ``descriptors`` (m, D) instead of their genomes; :meth:`drift` then needs
    the candidates' descriptors (``descriptors=``, or the ``describe``
    function a design session attaches: genomes → descriptors). ``genomes``
    still names the members (the archive the decision was made on).
    """

    model: ProjectionModel
    coords: np.ndarray
    genomes: np.ndarray
    selected: np.ndarray
    variant: str = "combined"
    penalty_weight: float = _PAPER.penalty_weight
    iteration: int = 0
    active: bool = True
    space: str = "genome"
    descriptors: Optional[np.ndarray] = None
    #: genomes (k, n) → descriptors (k, D); not saved (the session attaches its task's).
    describe: Optional[Callable] = field(default=None, repr=False)
    _cache: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self):
        self.genomes = float_array(self.genomes, "genomes", ndim=2, allow_empty=False)
        m, n = self.genomes.shape
        self.coords = float_array(self.coords, "coords", ndim=2, width=2)
        if self.coords.shape[0] != m:
            raise ValueError(f"coords has {self.coords.shape[0]} rows but genomes has {m}")
        if self.space not in SPACES:
            raise ValueError(f"space must be one of {SPACES}, got {self.space!r}")
        if self.space == "behaviour":
            if self.descriptors is None:
                raise ValueError("a behaviour-space decision needs the members' descriptors")
            self.descriptors = float_array(self.descriptors, "descriptors", ndim=2)
            if self.descriptors.shape[0] != m:
                raise ValueError(f"descriptors has {self.descriptors.shape[0]} rows but genomes has {m}")
        elif self.descriptors is not None:
            raise ValueError("descriptors belong to behaviour-space decisions (space='behaviour')")
        if self.model.dim != self.inputs.shape[1]:
            raise ValueError(f"the model maps {self.model.dim}-D points but the members' "
                             f"{'descriptors' if self.space == 'behaviour' else 'genomes'} are {self.inputs.shape[1]}-D")
        self.selected = _mask(self.selected, m)
        variants.get(self.variant)  # ValueError naming the known variants
        w = float(self.penalty_weight)
        if not (np.isfinite(w) and w >= 0):
            raise ValueError(f"penalty_weight must be finite and >= 0, got {self.penalty_weight!r}")
        self.penalty_weight = w
        self.iteration = int(self.iteration)
        self.active = bool(self.active)

    @classmethod
    def fit(cls, genomes, selected, *, variant: str = "combined", penalty_weight: float = _PAPER.penalty_weight, coords=None, perplexity: float = _PAPER.perplexity, seed: int = 0, iteration: int = 0, method: str = "auto", space: str = "genome", descriptors=None, model: Optional["ProjectionModel"] = None) -> "Decision":
        """Project ``genomes`` (m, n) with t-SNE (unless ``coords`` (m, 2) are
        given), fit T̂ and record the selection mask ``selected`` (m,).
        ``space="behaviour"``: project and fit the members' ``descriptors``
        (m, D) instead. ``model``: a T̂ already fit on these members (its
        training inputs and coordinates are used; neither t-SNE nor the GPs
        run): the model does not depend on the selection, so several
        selections of one archive can share it."""
        x = float_array(genomes, "genomes", ndim=2, allow_empty=False)
        m = x.shape[0]
        s = _mask(selected, m)
        variants.get(variant)
        if space not in SPACES:
            raise ValueError(f"space must be one of {SPACES}, got {space!r}")
        inputs = x
        if space == "behaviour":
            if descriptors is None:
                raise ValueError("a behaviour-space decision needs the members' descriptors")
            inputs = descriptors = float_array(descriptors, "descriptors", ndim=2)
            if inputs.shape[0] != m:
                raise ValueError(f"descriptors has {inputs.shape[0]} rows but genomes has {m}")
        elif descriptors is not None:
            raise ValueError("descriptors belong to behaviour-space decisions (space='behaviour')")
        if model is not None:
            if not isinstance(model, ProjectionModel):
                raise TypeError(f"model must be a ProjectionModel, got {type(model).__name__}")
            if model.training_genomes.shape != inputs.shape or not np.array_equal(model.training_genomes, inputs):
                raise ValueError("the model was fit on other members (its training inputs differ)")
            if coords is not None and not np.array_equal(float_array(coords, "coords", ndim=2, width=2), model.training_coords):
                raise ValueError("coords differ from the model's training coordinates")
            coords = model.training_coords
        elif coords is None:
            coords = project(inputs, perplexity=perplexity, seed=seed, method=method)
        else:
            coords = float_array(coords, "coords", ndim=2, width=2)
            if coords.shape[0] != m:
                raise ValueError(f"coords has {coords.shape[0]} rows but genomes has {m}")
        if model is None:
            model = ProjectionModel.fit(inputs, coords, seed=seed)
        return cls(model=model, coords=coords, genomes=x, selected=s, variant=variant, penalty_weight=penalty_weight,
                   iteration=iteration, space=space, descriptors=descriptors)

    @property
    def inputs(self) -> np.ndarray:
        """What the model was fit on: the members' genomes, or their
        descriptors in behaviour space."""
        return self.descriptors if self.space == "behaviour" else self.genomes

    @property
    def rule(self) -> str:
        """How the drift steers: ``"weighted"``, ``"feasibility"``, ``"lexicographic"`` or ``"calibrated"`` (:data:`udqd.variants.RULES`)."""
        return variants.get(self.variant).rule

    @property
    def gate(self) -> bool:
        """Whether candidates with drift ≥ ½ are kept out of the archive
        (:attr:`udqd.variants.Variant.gate`)."""
        return variants.get(self.variant).gate

    # -- scoring -----------------------------------------------------------

    @property
    def penalizes(self) -> bool:
        """Whether this decision adds to the penalty (active, and its variant penalises)."""
        return self.active and variants.get(self.variant).penalizes

    @property
    def seeds(self) -> bool:
        """Whether acting on this decision seeds the archive with its selection."""
        return variants.get(self.variant).seeds

    def _core(self) -> DriftModel:
        key = (id(self.model), id(self.coords), self.coords.shape, id(self.selected), self.selected.tobytes())
        if self._cache.get("key") != key:
            self._cache.clear()
            self._cache["core"] = DriftModel(self.model.training_genomes, self.model.alpha, self.model.y_mean, self.model.signal_variances, self.model.length_scales, self.coords, self.selected)
            self._cache["key"] = key
        return self._cache["core"]

    def held_out_drift(self) -> float:
        """The calibrated rule's threshold: the median drift of the selected
        elites when T̂ predicts each of them as if it had been left out of the
        fit (:meth:`ProjectionModel.leave_one_out`; drift against the map as
        it is). Candidates below it are as near the selection as a selected
        elite the model has not seen usually is. Cached."""
        self._core()  # drops the cache if the model or the selection changed
        if "held_out" not in self._cache:
            d = _drift_of_points(self.model.leave_one_out(), self.coords, self.selected)
            self._cache["held_out"] = float(np.median(d[self.selected]))
        return self._cache["held_out"]

    def _member_rows(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rows of x that equal an archive member, that member's index)."""
        lookup = self._cache.get("members")
        if lookup is None:
            lookup = {row.tobytes(): i for i, row in enumerate(self.genomes)}
            self._cache["members"] = lookup
        hits = [(r, lookup.get(row.tobytes())) for r, row in enumerate(x)]
        hits = [(r, i) for r, i in hits if i is not None]
        if not hits:
            return np.empty(0, int), np.empty(0, int)
        r, i = zip(*hits)
        return np.asarray(r), np.asarray(i)

    def _solutions(self, solutions) -> np.ndarray:
        return float_array(solutions, "solutions", ndim=2, width=self.genomes.shape[1])

    def _points(self, x: np.ndarray, descriptors) -> np.ndarray:
        """The model-space points of genomes ``x``: ``x`` itself, or in
        behaviour space their descriptors (given, or from ``describe``)."""
        if self.space == "genome":
            return x
        if descriptors is None:
            if self.describe is None:
                raise ValueError("a behaviour-space decision scores descriptors: pass descriptors= "
                                 "(or use the decision through its DesignSession, which describes genomes)")
            descriptors = self.describe(x) if len(x) else np.empty((0, self.descriptors.shape[1]))
        p = float_array(descriptors, "descriptors", ndim=2, width=self.descriptors.shape[1])
        if p.shape[0] != x.shape[0]:
            raise ValueError(f"{p.shape[0]} descriptors for {x.shape[0]} solutions")
        return p

    def drift(self, solutions, *, descriptors=None, exact_members: bool = False) -> np.ndarray:
        """d ∈ [0, 1] of each row of ``solutions`` (k, n) → (k,), in Rust
        (GP mean of both coordinates on one distance matrix, then nearest
        selected / deselected coordinates). d = 0.5 where both distances are
        0. ``exact_members``: see the class docstring. Agrees with
        :meth:`drift_sklearn` to ~1e-13 and is about ten times faster
        (docs/design.md §6, "Measurements"). In behaviour space the model
        scores ``descriptors`` (k, D) of the solutions (ignored in genome
        space)."""
        x = self._solutions(solutions)
        d = self._core().drift(self._points(x, descriptors))
        if exact_members and len(x):
            r, i = self._member_rows(x)
            if len(r):
                d[r] = self._core().drift_of_points(self.coords[i])
        return d

    def drift_sklearn(self, solutions, *, descriptors=None, exact_members: bool = False) -> np.ndarray:
        """:meth:`drift` via scikit-learn ``predict`` and scipy (reference)."""
        x = self._solutions(solutions)
        p = self.model.predict_sklearn(self._points(x, descriptors))
        if exact_members and len(x):
            r, i = self._member_rows(x)
            p[r] = self.coords[i]
        return _drift_of_points(p, self.coords, self.selected)

    def predict(self, points) -> np.ndarray:
        """T̂ of each row (k, n) → (k, 2): genomes, or in behaviour space descriptors."""
        return self.model.predict(points)

    # -- plain-array export ------------------------------------------------

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The decision as plain arrays and 0-d scalars/strings (safe for
        ``np.savez(..., allow_pickle=False)``)."""
        out = {
            "format": np.array(_FORMAT_DECISION),
            "genomes": self.genomes.copy(),
            "coords": self.coords.copy(),
            "selected": self.selected.copy(),
            "variant": np.array(self.variant),
            "penalty_weight": np.array(self.penalty_weight),
            "iteration": np.array(self.iteration),
            "active": np.array(self.active),
            "space": np.array(self.space),
        }
        if self.space == "behaviour":
            out["descriptors"] = self.descriptors.copy()
        for k, v in self.model.to_arrays().items():
            if k == "training_genomes" and np.array_equal(v, self.inputs):
                continue  # the same data as `genomes`: stored once
            if k == "training_coords" and np.array_equal(v, self.coords):
                continue
            out["model_" + k] = v
        return out

    @classmethod
    def from_arrays(cls, d) -> "Decision":
        """Inverse of :meth:`to_arrays` (a dict or an ``np.load`` result)."""
        _check_format(d, _FORMAT_DECISION, "a decision")
        try:
            # Files from before behaviour space hold no "space": genome.
            space = str(np.asarray(d["space"])) if "space" in d.keys() else "genome"
            if space not in SPACES:
                raise ValueError(f"decision space must be one of {SPACES}, got {space!r}")
            desc = d["descriptors"] if space == "behaviour" else None
            md = {k[len("model_"):]: d[k] for k in d.keys() if k.startswith("model_")}
            md.setdefault("training_genomes", desc if desc is not None else d["genomes"])
            md.setdefault("training_coords", d["coords"])
            model = ProjectionModel.from_arrays(md)
            return cls(model=model, coords=d["coords"], genomes=d["genomes"], selected=np.asarray(d["selected"]), variant=str(np.asarray(d["variant"])), penalty_weight=float(np.asarray(d["penalty_weight"])), iteration=int(np.asarray(d["iteration"])), active=bool(np.asarray(d["active"])), space=space, descriptors=desc)
        except KeyError as exc:
            raise ValueError(f"decision arrays lack {exc.args[0]!r}") from None

    def __repr__(self) -> str:
        m, n = self.genomes.shape
        return f"Decision(m={m}, n={n}, selected={int(self.selected.sum())}, variant={self.variant!r}, penalty_weight={self.penalty_weight}, iteration={self.iteration}, active={self.active}, space={self.space!r})"


def archive_drift(decision: Decision, archive, *, exact_members: bool = False) -> np.ndarray:
    """Drift of ``archive``'s elites (``archive.data()`` order) from
    ``decision``, in the decision's space: a behaviour-space decision reads
    the elites' descriptors from the archive's ``"descriptor"`` field when
    every elite has one, and describes the elites otherwise (its
    ``describe``)."""
    from .tasks.base import DESCRIPTOR_FIELD

    sol = archive.data("dict", fields="solution")
    if not len(sol):
        return np.zeros(0)
    if getattr(decision, "space", "genome") == "genome":  # any object with drift(genomes)
        return decision.drift(sol, exact_members=True) if exact_members else decision.drift(sol)
    desc = None
    if DESCRIPTOR_FIELD in archive.extra_fields:
        desc = archive.data("dict", fields=DESCRIPTOR_FIELD)
        if np.isnan(desc).any():
            desc = None
    return decision.drift(sol, descriptors=desc, exact_members=exact_members)


def _drift_of_points(p: np.ndarray, coords: np.ndarray, selected: np.ndarray) -> np.ndarray:
    from scipy.spatial.distance import cdist

    ds = cdist(p, coords[selected]).min(axis=1)
    dd = cdist(p, coords[~selected]).min(axis=1)
    t = ds + dd
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(t > 0, ds / np.where(t > 0, t, 1.0), 0.5)


# --------------------------------------------------------------------------
# 4. Penalised objective
# --------------------------------------------------------------------------


def penalized_objective(objective, solutions, decisions: Sequence[Decision], *, minimize: bool = True,
                        descriptors=None, with_rejected: bool = False):
    """The objective adjusted by the chained decisions (docs/design.md §6 step 5).

    **Weighted** decisions (variants ``"udhm"``, ``"combined"``): penalty
    p(x) = Σ_i w_i · d_i(x) over the active ones, with w_i each decision's
    ``penalty_weight``; then

        minimised: f'(x) = f(x) · (1 + p(x)),   maximised: f'(x) = f(x) · (1 − p(x)).

    With one weight w for all decisions this is docs/design.md's f·(1 ± w·Σ d_i) and,
    for one decision, the paper's f·(1 − w_p·d). The scaling assumes f ≥ 0
    (as in the paper's tasks); for a negative f it rewards drift.

    **Weight-free** decisions (rule ``"feasibility"``): x is feasible when
    it is nearer every such decision's selection than its deselection
    (worst d_j(x) < ½); the objective becomes
    :func:`feasibility_objective` of f' (feasible beats infeasible, among
    feasible the better f', among infeasible the smaller violation
    Σ_j max(0, d_j − ½)). **Calibrated** decisions (rule ``"calibrated"``)
    join the same rule with their own threshold τ_j
    (:meth:`Decision.held_out_drift`) in place of ½.

    **Lexicographic** decisions (rule ``"lexicographic"``): the worst drift
    over such decisions orders the candidates first, f' only breaks ties
    (:func:`lexicographic_objective`; the limit w → ∞ of the weighted
    rule).

    **Gated** decisions (:attr:`Decision.gate`) also reject x when
    d(x) ≥ ½: such a candidate is not to be inserted at all.

    Retracting a decision (``active = False``) removes its term.
    ``descriptors`` (k, D): the solutions' behaviour descriptors, for
    behaviour-space decisions (else they describe the genomes themselves).
    Returns ``(new_objective (k,), penalty (k,))``, penalty = p + violation
    (+ the lexicographic worst drift);
    with ``with_rejected``, also the (k,) mask of the gated-out solutions.
    """
    f = float_array(objective, "objective", ndim=1)
    k = f.shape[0]
    x = np.asarray(solutions)
    if x.ndim != 2 or x.shape[0] != k:
        raise ValueError(f"solutions must have shape ({k}, n) to match objective, got {x.shape}")
    p = np.zeros(k)
    worst, violation = None, np.zeros(k)  # Deb: the worst d - threshold (feasible < 0), summed excess
    first = None  # the worst drift of the lexicographic decisions
    rejected = np.zeros(k, dtype=bool)
    for dec in decisions:
        if not isinstance(dec, Decision):
            raise TypeError(f"decisions must be Decision objects, got {type(dec).__name__}")
        if not (dec.penalizes and k):
            continue
        if dec.rule in ("feasibility", "calibrated"):
            d = dec.drift(x, descriptors=descriptors)
            # Deb's rule on d < threshold: ½, or the model's own (held-out) drift.
            margin = d - (FEASIBLE_DRIFT if dec.rule == "feasibility" else dec.held_out_drift())
            worst = margin if worst is None else np.maximum(worst, margin)
            violation += np.maximum(0.0, margin)
        elif dec.rule == "lexicographic":
            d = dec.drift(x, descriptors=descriptors)
            first = d if first is None else np.maximum(first, d)
        elif dec.penalty_weight != 0.0 or dec.gate:
            d = dec.drift(x, descriptors=descriptors)
            p += dec.penalty_weight * d
        if dec.gate:
            rejected |= ~(d < FEASIBLE_DRIFT)
    new = f * (1.0 + p) if minimize else f * (1.0 - p)
    if worst is not None:
        new = feasibility_objective(new, worst < 0.0, violation, minimize=minimize)
    if first is not None:
        new = lexicographic_objective(new, first, minimize=minimize)
        violation = violation + first
    if with_rejected:
        return new, p + violation, rejected
    return new, p + violation


def _squash(f: np.ndarray) -> np.ndarray:
    """A strictly increasing map of the reals onto (−1, 1): t/(1 + |t|) with
    t = sign(f)·log(1 + |f|). The log keeps the relative resolution about
    1e-16·(1 + |t|)² (≈ 1e-14 at |f| = 4000, ≈ 5e-11 at the largest
    double), where f/(1 + |f|) alone would lose it as |f|² grows."""
    t = np.sign(f) * np.log1p(np.abs(f))
    return t / (1.0 + np.abs(t))


def feasibility_objective(objective, feasible, violation, *, minimize: bool = True) -> np.ndarray:
    """Deb's constrained-domination rule as one number the archive compares
    (Deb 2000, "An efficient constraint handling method for genetic
    algorithms"): no weight to tune.

    A feasible solution gets a strictly monotone squash of its objective into
    (−1, 1) (:func:`_squash`: the better objective stays the better number);
    an infeasible one gets 2 + violation (minimised) or −2 − violation
    (maximised), beyond every feasible value. So within a cell a feasible
    elite beats an infeasible one, two feasible ones compare by objective,
    two infeasible ones by violation (the smaller wins); equal inputs give
    equal numbers (a tie keeps the incumbent, as for any objective).
    """
    f = float_array(objective, "objective", ndim=1)
    ok = np.asarray(feasible, dtype=bool)
    v = float_array(violation, "violation", ndim=1)
    if ok.shape != f.shape or v.shape != f.shape:
        raise ValueError(f"feasible and violation must have shape {f.shape}, got {ok.shape} and {v.shape}")
    bad = 2.0 + v
    return np.where(ok, _squash(f), bad if minimize else -bad)


#: The lexicographic rule's drift resolution: drifts closer than this tie,
#: and the objective decides (far below what the model can tell apart).
DRIFT_RESOLUTION = 2.0 ** -24


def lexicographic_objective(objective, drift, *, minimize: bool = True) -> np.ndarray:
    """The drift first, the objective second, as one number the archive
    compares: a lexicographic order of (drift, objective), which needs no
    weight (the weighted rule's limit as w_p → ∞).

    The drift (in [0, 1]) is rounded down to :data:`DRIFT_RESOLUTION`; the
    objective's squash (:func:`_squash`) fills the interval below the next
    step, so a lower drift always wins and equal drifts compare by
    objective. Minimised: level + step·u, maximised: −level + step·u, with
    u ∈ [0, 1) increasing with the objective (in ties the objective is told
    apart to about 1e-4 at |f| = 400, 0.05 at |f| = 1e5)."""
    f = float_array(objective, "objective", ndim=1)
    d = float_array(drift, "drift", ndim=1)
    if d.shape != f.shape:
        raise ValueError(f"drift must have shape {f.shape}, got {d.shape}")
    level = np.floor(np.clip(d, 0.0, 1.0) / DRIFT_RESOLUTION) * DRIFT_RESOLUTION
    # u in [0, 1): 0.5·(1 + squash) lies in (0, 1); scaled below 1 so the
    # step is never reached by rounding.
    u = 0.5 * (1.0 + _squash(f)) * (1.0 - 2.0 ** -20)
    return level + DRIFT_RESOLUTION * u if minimize else -level + DRIFT_RESOLUTION * u
