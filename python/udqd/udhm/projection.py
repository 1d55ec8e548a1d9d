"""T̂, the projection model: two GP regressions from an elite (genome, or
behaviour descriptor) to each coordinate of its place on the similarity map
(paper §3, docs/design.md §6 step 2), fit exactly or, for large archives,
with hyperparameters from a subsample (:mod:`udqd._gp_scalable`;
docs/model-scale.md)."""

from __future__ import annotations

from contextlib import contextmanager
from typing import Optional

import numpy as np

from .._checks import float_array
from .._io import StateError
from .._core import DriftModel
from .._gp_likelihood import lbfgs_optimizer

__all__ = ["EXACT_FIT_LIMIT", "FIT_METHODS", "SUBSAMPLE_SIZE", "ProjectionModel", "fit_method", "mean_pairwise_distance"]

#: Jitter on the GP kernel matrix's diagonal (scikit-learn's ``alpha``).
_GP_ALPHA = 1e-10

_FORMAT_MODEL = "udqd.projection_model/1"


def _check_format(d, expected: str, what: str) -> None:
    """Raise unless the arrays ``d`` carry the format tag ``expected`` (an
    absent tag is taken as the expected one: files from before the tags)."""
    fmt = str(np.asarray(d.get("format", expected)))
    if fmt != expected:
        raise StateError(f"not {what}: format {fmt!r}, expected {expected!r}")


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
#: by default, hyperparameters come from a subsample (docs/model-scale.md).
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
    from .tsne import available_cores

    if n_jobs is None:
        return min(2, available_cores())
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, (int, np.integer)) or n_jobs < 1:
        raise ValueError(f"n_jobs must be an integer >= 1, got {n_jobs!r}")
    return min(2, int(n_jobs))


def _per_coordinate(work, n_jobs: int) -> list:
    """``[work(0), work(1)]``, on two threads when ``n_jobs`` > 1 (the
    factorisations release the GIL: :mod:`udqd._gp_scalable`)."""
    if n_jobs > 1:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=2) as pool:
            return list(pool.map(work, range(2)))
    return [work(c) for c in range(2)]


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

    The fit runs with BLAS held to one thread (threadpoolctl): with two
    OpenBLAS threads the fitted noise changed in the 8th digit, i.e. the
    result depended on the thread count (and on 2 busy cores the fit was
    6–7 times slower; docs/design.md §6, "Measurements").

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
        :data:`SUBSAMPLE_SIZE`) drawn uniformly (seeded by ``seed``),
        then solves the posterior exactly on all m
        (one Cholesky factorisation per coordinate;
        :mod:`udqd._gp_scalable`); ``"auto"`` (default) is ``"exact"`` up
        to :data:`EXACT_FIT_LIMIT` elites and ``"subsample"`` above
        (docs/model-scale.md). ``subsample`` ≥ m is the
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
        """Hyperparameters from ``size`` elites drawn uniformly (the exact
        fit's kernel, start and bounds, the start's length scale from all
        elites), then α on all of them (:mod:`udqd._gp_scalable`)."""
        from threadpoolctl import threadpool_limits

        from .. import _gp_scalable

        m = x.shape[0]
        l0 = _gp_scalable.mean_pairwise_distance(x)
        if not l0 > 0:
            raise ValueError("all genomes are identical: the length scale is undefined")
        idx = _gp_scalable.random_subsample(m, size, seed)
        ym = np.array([y[:, c].mean() for c in range(2)])

        def one(c: int):
            yc = y[:, c] - ym[c]
            gp = _fit_coordinate_gp(x[idx], yc[idx], _coordinate_variance(y[:, c]), l0, seed, sklearn_objective)
            h = _hyperparameters(gp)
            return h, _gp_scalable.posterior_weights(x, yc, h[0], h[1], h[2], _GP_ALPHA)

        with threadpool_limits(1), _quiet_bounds():  # one BLAS thread per coordinate: the same bits for any n_jobs
            (h0, a0), (h1, a1) = _per_coordinate(one, n_jobs)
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
            from .._gp_scalable import inverse_diagonal

            def one(c: int) -> None:
                diag = inverse_diagonal(x, self.signal_variances[c], self.length_scales[c], self.noise[c] + _GP_ALPHA)
                out[:, c] = self.training_coords[:, c] - self.alpha[:, c] / diag

            with threadpool_limits(1):  # one BLAS thread per coordinate, the coordinates side by side
                _per_coordinate(one, _fit_threads(None))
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
