"""A Gaussian-process surrogate of one output: fitted by scikit-learn,
predicted in Rust (:class:`udqd._core.GpPredictor`).

SAIL (:class:`udqd.Sail`) fits one per modelled output and asks each for
tens of thousands of predictions per round; scikit-learn's ``predict``
pays Python and numpy overhead per call, the Rust predictor computes a
batch in two dgemms (docs/sail.md, ``benches/sail.py``). The numbers are
scikit-learn's own: the Rust mean and spread equal
``GaussianProcessRegressor.predict(X, return_std=True)`` to rounding
(tests/search/test_sail.py).
"""

from __future__ import annotations

import numpy as np

from .. import _core
from .._checks import float_array

#: Kernels a surrogate can use: SAIL's squared exponential (``covSEard``)
#: or Matérn ν = 5/2, both with one length scale per input (ARD).
KERNELS = ("rbf", "matern52")


class GaussianProcess:
    """A GP regression of one output on inputs in a box.

    The inputs are scaled to the unit cube (``lower``, ``upper``), the
    target is normalised (scikit-learn's ``normalize_y``), and the kernel is
    ``c · k(x, x') + noise · δ`` with an ARD ``k`` (:data:`KERNELS`). The
    hyperparameters are found by scikit-learn's marginal-likelihood fit
    (L-BFGS-B, at most ``max_fun`` likelihood evaluations as SAIL's 100)
    started from the previous fit's, or kept as they are
    (``optimize=False``).

    Args:
        lower, upper: the inputs' box (the task's bounds).
        kernel: ``"rbf"`` (default, SAIL's) or ``"matern52"``.
        max_fun: likelihood evaluations per hyperparameter fit.
    """

    def __init__(self, lower, upper, *, kernel: str = "rbf", max_fun: int = 100):
        self.lower = float_array(lower, "lower", ndim=1)
        self.upper = float_array(upper, "upper", ndim=1, width=len(self.lower))
        if not np.all(self.upper > self.lower):
            raise ValueError("every upper bound must be above its lower bound")
        if kernel not in KERNELS:
            raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
        if isinstance(max_fun, bool) or int(max_fun) != max_fun or max_fun < 1:
            raise ValueError(f"max_fun must be an integer of at least 1, got {max_fun!r}")
        self.kernel = kernel
        self.max_fun = int(max_fun)
        #: log hyperparameters (scikit-learn's ``kernel_.theta``) of the last fit.
        self.theta: np.ndarray | None = None
        self.regressor = None
        self._predictors: dict[bool, _core.GpPredictor] = {}

    @property
    def dim(self) -> int:
        return len(self.lower)

    def _scale(self, x) -> np.ndarray:
        return (x - self.lower) / (self.upper - self.lower)

    def _kernel(self):
        from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Matern, WhiteKernel

        d = self.dim
        shape = RBF(np.ones(d), (1e-2, 1e2)) if self.kernel == "rbf" else Matern(np.ones(d), (1e-2, 1e2), nu=2.5)
        k = ConstantKernel(1.0, (1e-3, 1e3)) * shape + WhiteKernel(1e-2, (1e-10, 1.0))
        if self.theta is not None:
            k = k.clone_with_theta(self.theta)
        return k

    def _optimizer(self, obj_func, initial_theta, bounds):
        from scipy.optimize import minimize

        res = minimize(obj_func, initial_theta, method="L-BFGS-B", jac=True, bounds=bounds,
                       options={"maxfun": self.max_fun})
        return res.x, res.fun

    def fit(self, x, y, *, optimize: bool = True) -> "GaussianProcess":
        """Fit to inputs ``x`` (n, dim) and targets ``y`` (n,); with
        ``optimize=False`` keep the last fit's hyperparameters (the first
        fit always optimises)."""
        from sklearn.exceptions import ConvergenceWarning
        from sklearn.gaussian_process import GaussianProcessRegressor
        import warnings

        x = float_array(x, "x", ndim=2, width=self.dim)
        y = float_array(y, "y", ndim=1)
        if len(y) != len(x):
            raise ValueError(f"{len(y)} targets for {len(x)} inputs")
        if len(x) < 2:
            raise ValueError(f"a GP needs at least 2 training points, got {len(x)}")
        optimize = optimize or self.theta is None
        gpr = GaussianProcessRegressor(self._kernel(), normalize_y=True,
                                       optimizer=self._optimizer if optimize else None)
        with warnings.catch_warnings():
            # A hyperparameter at its bound is expected (a gene the output
            # does not depend on gets the longest length scale).
            warnings.simplefilter("ignore", ConvergenceWarning)
            gpr.fit(self._scale(x), y)
        self.regressor = gpr
        self.theta = np.array(gpr.kernel_.theta)
        self._predictors = {}
        return self

    @property
    def fitted(self) -> bool:
        return self.regressor is not None

    def hyperparameters(self) -> dict:
        """``amplitude``, ``length_scale`` (in the unit cube) and ``noise`` of the last fit."""
        if self.regressor is None:
            raise RuntimeError("fit the GP first")
        k = self.regressor.kernel_
        return {"amplitude": float(k.k1.k1.constant_value),
                "length_scale": np.atleast_1d(np.asarray(k.k1.k2.length_scale, dtype=np.float64)),
                "noise": float(k.k2.noise_level)}

    def predictor(self, std: bool = True) -> _core.GpPredictor:
        """The Rust predictor of the last fit (with the spread or the mean only)."""
        if self.regressor is None:
            raise RuntimeError("fit the GP first")
        p = self._predictors.get(std)
        if p is None:
            from scipy.linalg import solve_triangular

            gpr, h = self.regressor, self.hyperparameters()
            l_inv = None
            if std:
                n = len(gpr.X_train_)
                l_inv = np.ascontiguousarray(solve_triangular(gpr.L_, np.eye(n), lower=True))
            p = _core.GpPredictor(np.ascontiguousarray(gpr.X_train_), h["length_scale"] * np.ones(self.dim),
                                  np.ascontiguousarray(np.ravel(gpr.alpha_)), h["amplitude"], h["noise"],
                                  float(np.ravel(gpr._y_train_mean)[0]), float(np.ravel(gpr._y_train_std)[0]),
                                  l_inv, self.kernel)
            self._predictors[std] = p
        return p

    def predict(self, x, return_std: bool = False):
        """Mean (k,) of the GP at ``x`` (k, dim), or ``(mean, std)``; in Rust."""
        x = float_array(x, "x", ndim=2, width=self.dim)
        return self.predictor(return_std).predict(self._scale(x), return_std)
