"""NeuralFoil on a whole batch of airfoils in one call.

NeuralFoil's network is vectorised over its Kulfan (CST) inputs, but its
``get_aero_from_coordinates`` takes one airfoil: it normalises the
coordinates and fits 8 + 8 Kulfan weights, a leading-edge weight and a
trailing-edge thickness by least squares, one airfoil at a time
(AeroSandbox's ``Airfoil.normalize`` and ``get_kulfan_parameters``). Here
the same normalisation and the same least-squares fit run for the whole
batch at once (numpy; a Python loop over 10 000 airfoils costs seconds),
and the network is called once. The results equal NeuralFoil's own call on
each airfoil's coordinates to rounding (``benches/airfoil.py`` checks it).
"""

from __future__ import annotations

from math import comb

import numpy as np

#: NeuralFoil's networks (its ``model_size``), smallest to largest.
MODEL_SIZES = ("xxsmall", "xsmall", "small", "medium", "large", "xlarge", "xxlarge", "xxxlarge")
#: Kulfan weights per side that NeuralFoil's networks take.
N_WEIGHTS = 8


def require_neuralfoil():
    """The ``neuralfoil`` module, or an ImportError that says how to install it."""
    try:
        import neuralfoil
    except ImportError as exc:
        raise ImportError('the airfoil task needs NeuralFoil and AeroSandbox: pip install "udqd[airfoil]"') from exc
    return neuralfoil


def normalize(coords: np.ndarray):
    """AeroSandbox's ``Airfoil.normalize`` for a batch (N, P, 2) of Selig-ordered
    outlines: leading edge (the point farthest from the trailing edge's
    midpoint) to (0, 0), trailing edge to (1, 0), chord 1. Returns the
    normalised outlines, the rotation in degrees and the scale factor."""
    c = np.asarray(coords, dtype=np.float64)
    rows = np.arange(len(c))
    te = (c[:, 0] + c[:, -1]) / 2
    dist = np.linalg.norm(c - te[:, None], axis=2)
    le = np.argmax(dist, axis=1)
    scale = 1.0 / dist[rows, le]
    moved = (c - c[rows, le][:, None]) * scale[:, None, None]
    te = (moved[:, 0] + moved[:, -1]) / 2
    angle = -np.arctan2(te[:, 1], te[:, 0])
    cos, sin = np.cos(angle)[:, None], np.sin(angle)[:, None]
    x, y = moved[..., 0], moved[..., 1]
    out = np.stack([cos * x - sin * y, sin * x + cos * y], axis=2)
    return out, np.degrees(angle), scale


def kulfan_parameters(coords: np.ndarray) -> dict:
    """AeroSandbox's least-squares Kulfan fit (``get_kulfan_parameters``,
    N1 = 0.5, N2 = 1, with the leading-edge modification) of normalised
    outlines (N, P, 2), for the whole batch: weights as (8, N) arrays, the
    layout NeuralFoil's vectorised call reads."""
    c = np.asarray(coords, dtype=np.float64)
    a, y = _design(c), c[..., 1]
    sol = _lstsq(a, y)
    # AeroSandbox refits without the thickness where it came out negative.
    neg = sol[:, -1] < 0
    if np.any(neg):
        sol[neg, :-1] = _lstsq(a[neg, :, :-1], y[neg])
        sol[neg, -1] = 0.0
    return {"lower_weights": sol[:, :N_WEIGHTS].T, "upper_weights": sol[:, N_WEIGHTS:2 * N_WEIGHTS].T,
            "leading_edge_weight": sol[:, -2], "TE_thickness": sol[:, -1]}


def _design(c: np.ndarray) -> np.ndarray:
    """The least-squares matrices (N, P, 18) of get_kulfan_parameters:
    columns = 8 lower weights, 8 upper weights, the leading-edge weight,
    the trailing-edge thickness; a point is on the upper surface up to the
    leading edge (the smallest x)."""
    n, p, _ = c.shape
    x = c[..., 0]
    om = 1 - x
    upper = (np.arange(p)[None, :] <= np.argmin(x, axis=1)[:, None])[..., None]
    # Bernstein terms C(7, i) x^i (1 - x)^(7 - i), the powers by running
    # products (a float power per element costs several times more).
    ones = np.ones((n, p, 1))
    xp = np.cumprod(np.concatenate([ones, np.repeat(x[..., None], N_WEIGHTS - 1, axis=2)], axis=2), axis=2)
    op = np.cumprod(np.concatenate([ones, np.repeat(om[..., None], N_WEIGHTS - 1, axis=2)], axis=2), axis=2)
    k = np.array([comb(N_WEIGHTS - 1, i) for i in range(N_WEIGHTS)], dtype=np.float64)
    with np.errstate(invalid="ignore"):
        shape = (np.sqrt(x) * om)[..., None] * k * xp * op[..., ::-1]
    a = np.empty((n, p, 2 * N_WEIGHTS + 2))
    a[..., :N_WEIGHTS] = np.where(upper, 0.0, shape)
    a[..., N_WEIGHTS:2 * N_WEIGHTS] = np.where(upper, shape, 0.0)
    a[..., -2] = x * np.maximum(om, 0) ** (N_WEIGHTS + 0.5)
    a[..., -1] = np.where(upper[..., 0], x / 2, -x / 2)
    return a


def _lstsq(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Least squares for a stack of systems (N, P, K) x = (N, P) by the normal
    equations, one batched product and one batched 18 × 18 solve (numpy's
    ``lstsq`` takes one system at a time, a batched QR costs 3 times more).
    The fit's matrices have a condition number near 1e3, so squaring it
    keeps the weights within 1e-11 of AeroSandbox's SVD solution."""
    at = np.swapaxes(a, 1, 2)
    return np.linalg.solve(at @ a, (at @ b[..., None]))[..., 0]


def evaluate(coords, *, alpha: float, re: float, model_size: str = "xlarge", n_crit: float = 9.0) -> dict:
    """NeuralFoil's ``CL``, ``CD`` and ``analysis_confidence`` (each (N,)) for
    a batch of Selig-ordered outlines (N, P, 2), in one network call."""
    nf = require_neuralfoil()
    if model_size not in MODEL_SIZES:
        raise ValueError(f"model_size must be one of {', '.join(MODEL_SIZES)}, got {model_size!r}")
    c = np.asarray(coords, dtype=np.float64)
    if len(c) == 0:
        return {k: np.empty(0) for k in ("CL", "CD", "analysis_confidence")}
    norm, delta_alpha, scale = normalize(c)
    params = kulfan_parameters(norm)
    out = nf.get_aero_from_kulfan_parameters(params, alpha=alpha + delta_alpha, Re=re / scale, n_crit=n_crit,
                                             model_size=model_size)
    return {k: np.asarray(out[k], dtype=np.float64).reshape(-1) for k in ("CL", "CD", "analysis_confidence")}
