"""The log marginal likelihood of T̂'s kernel with the genomes' distances
computed once, for fitting its hyperparameters.

:class:`~udqd.udhm.ProjectionModel` fits each GP with scikit-learn's
``GaussianProcessRegressor`` and its L-BFGS-B search. At each of the ~70
evaluations of that search, scikit-learn recomputes the pairwise distances
of the genomes (14 or 92 genes) and a 3-D kernel-gradient tensor, and gets K⁻¹ from a
full solve against the identity: about 3/4 of a model fit. Written by hand
because scikit-learn has no way to reuse the distances between evaluations;
the fit is 2–3 times faster with it (docs/design.md §6, "Measurements"). The
objective is the same: the kernel

    c · Matérn_{ν=3/2}(d / l) + n · δ,    Matérn_{3/2}(r) = (1 + √3 r) e^{−√3 r},

the same ``alpha`` added to the diagonal, in the same log-transformed
hyperparameters θ = (log c, log l, log n). It agrees with
``GaussianProcessRegressor.log_marginal_likelihood``: the likelihood to
about 1e-13 (relative), the gradient to about 1e-12 of its largest
component (tests/udhm/test_udhm.py). Here d stays fixed, each evaluation is a few
element-wise passes, one Cholesky factorisation and one inverse from it
(LAPACK ``dpotri``), and the traces use only K⁻¹'s lower triangle.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import cho_solve, lapack
from scipy.spatial.distance import pdist, squareform

_SQRT3 = math.sqrt(3.0)


class MaternLikelihood:
    """Log marginal likelihood of the targets ``y`` (m,) under the kernel
    above on the inputs ``x`` (m, n), and its gradient in θ."""

    def __init__(self, x: np.ndarray, y: np.ndarray, alpha: float):
        self.distances = squareform(pdist(x))
        self.y = np.asarray(y, dtype=float)
        self.alpha = float(alpha)
        self._diag = np.diag_indices(len(self.y))

    def __call__(self, theta) -> tuple[float, np.ndarray]:
        """(log marginal likelihood, its gradient in θ); (−inf, 0) where the
        kernel matrix is not positive definite, as scikit-learn answers."""
        c, length, noise = np.exp(np.asarray(theta, dtype=float))
        m = len(self.y)
        r = self.distances * (_SQRT3 / length)
        e = np.exp(-r)
        matern = (1.0 + r) * e
        k = c * matern
        k[self._diag] += noise + self.alpha
        chol, info = lapack.dpotrf(k, lower=1, clean=1, overwrite_a=1)
        if info != 0:
            return -np.inf, np.zeros(3)
        a = cho_solve((chol, True), self.y, check_finite=False)
        lml = -0.5 * float(self.y @ a) - float(np.log(np.diag(chol)).sum()) - m / 2 * math.log(2 * math.pi)
        # K⁻¹'s lower triangle (the upper one stays 0: `clean` zeroed it).
        k_inv, info = lapack.dpotri(chol, lower=1)
        if info != 0:
            return -np.inf, np.zeros(3)
        inv_diag = np.diag(k_inv).copy()

        def half_trace(g: np.ndarray) -> float:
            """½ tr((a aᵀ − K⁻¹) g) for a symmetric g, from K⁻¹'s lower triangle."""
            full = 2.0 * float(np.vdot(k_inv, g)) - float(inv_diag @ np.diag(g))
            return 0.5 * (float(a @ (g @ a)) - full)

        # ∂K/∂log c = c·Matérn, ∂K/∂log l = c·3(d/l)²·e^{−√3 d/l} = c·r²·e,
        # ∂K/∂log n = n·I.
        grad = np.array([
            c * half_trace(matern),
            c * half_trace(r * r * e),
            0.5 * noise * (float(a @ a) - float(inv_diag.sum())),
        ])
        return lml, grad


def lbfgs_optimizer(x: np.ndarray, y: np.ndarray, alpha: float):
    """An ``optimizer`` for ``GaussianProcessRegressor``: scikit-learn's own
    search (``scipy.optimize.minimize``, L-BFGS-B, the same start and
    bounds) on :class:`MaternLikelihood` of ``x``, ``y`` instead of the
    regressor's objective. The regressor must be fit on the same ``x``,
    ``y`` and ``alpha`` with the kernel above."""
    from scipy.optimize import minimize

    lml = MaternLikelihood(x, y, alpha)

    def objective(theta):
        value, grad = lml(theta)
        return -value, -grad

    def optimizer(obj_func, initial_theta, bounds):
        res = minimize(objective, initial_theta, method="L-BFGS-B", jac=True, bounds=bounds)
        return res.x, res.fun

    return optimizer
