"""PARSEC airfoils around the RAE2822, as surrogate-assisted illumination
(SAIL, Gaier et al. 2017) builds them (``domains/parsec`` of ``agaier/sail``).

A shape has 12 PARSEC parameters; 10 are free genes in [0, 1], scaled to
SAIL's ranges (its ``raeRange_aft.mat``; the comment table in its
``expressParsec.m`` disagrees with that file, and the file is what SAIL
ran), and the trailing edge's position and thickness are frozen at the base
airfoil's values (``raeParsec_aft.mat``). Each surface is a polynomial
``z(x) = Σ a_n x^(n - 1/2)``, n = 1..6, whose six coefficients solve the
six PARSEC conditions (SAIL's ``solveParsec.m``). Everything here works on
a batch at once (numpy), since a MAP-Elites generation is a batch. The
same geometry in Rust (``rust/src/parsec.rs``: ``udqd._core.parsec_shapes``
for validity and area, ``udqd._core.parsec_surfaces``) serves SAIL's
acquisition, where each round asks for tens of thousands of shapes; it
equals this module's numbers to rounding (tests/tasks/test_airfoil.py).
"""

from __future__ import annotations

import numpy as np

#: The free genes, in genome order (SAIL's 12 parameters without Z_Te and dZ_Te).
GENE_NAMES = ("rLeUp", "X_up", "Z_up", "Z_XXup", "rLeLo", "X_lo", "Z_lo", "Z_XXlo", "a_Te", "b_Te")
#: (lower, upper) of each gene's physical value, from SAIL's raeRange_aft.mat.
RANGES = np.array([
    (0.00375, 0.05),     # rLeUp: upper leading-edge radius
    (0.15, 0.5175),      # X_up: chord station of the upper crest
    (0.044, 0.1588),     # Z_up: height of the upper crest
    (-1.0, 0.3),         # Z_XXup: curvature at the upper crest
    (0.00375, 0.05),     # rLeLo: lower leading-edge radius
    (0.3, 0.6),          # X_lo: chord station of the lower crest
    (-0.12, -0.04),      # Z_lo: height of the lower crest (negative: below the chord)
    (-1.5, -0.3),        # Z_XXlo: curvature at the lower crest (of the flipped surface -z)
    (-10.0, 10.0),       # a_Te: trailing-edge direction, degrees
    (-10.0, 20.0),       # b_Te: trailing-edge wedge angle, degrees
])
#: The RAE2822 base in genes (SAIL's raeParsec_aft.mat without its two frozen entries).
BASE_GENOME = np.array([0.115455731631420, 0.769456784342656, 0.139077011276969, 0.278798623701840,
                        0.124359615964012, 0.151578562448986, 0.751881051352209, 0.307595979711475,
                        0.262943052636945, 0.762983847665074])
#: Frozen trailing edge: Z_Te = -0.01 + 0.51162532 * 0.02 and dZ_Te = 0.002 + 0 * 0.0006
#: (raeParsec_aft.mat's normalised values in raeRange_aft.mat's ranges).
Z_TE = -0.01 + 0.511625320287671 * 0.02
DZ_TE = 0.002
#: SAIL's getValidity: a crest may sit at most this far (in x and in z) from its PARSEC target.
CREST_TOLERANCE = 0.1
#: Points per surface (SAIL's cosspace(0, 1, 200)).
N_POINTS = 200


#: Factors of the crest-curvature condition, SAIL's solveParsec.m verbatim (see :func:`_system`).
SAIL_CURVATURE_FACTORS = np.array([-1 / 4, 3 / 4, 15 / 4, 35 / 4, 53 / 4, 99 / 4])


def cosspace(n: int) -> np.ndarray:
    """``n`` chord stations in [0, 1], dense at both edges (SAIL's ``cosspace``)."""
    return 0.5 * (1.0 - np.cos(np.linspace(0.0, np.pi, n)))


def physical(genes) -> np.ndarray:
    """Genes (N, 10) in [0, 1] → the free PARSEC parameters (N, 10) in SAIL's ranges."""
    g = np.asarray(genes, dtype=np.float64)
    return RANGES[:, 0] + g * (RANGES[:, 1] - RANGES[:, 0])


def _system(x_crest: np.ndarray) -> np.ndarray:
    """The (N, 6, 6) PARSEC condition matrices of solveParsec.m's getXmatrix:
    rows = z(1), z(X), z'(1), z'(X), z''(X), the leading-edge term."""
    n = len(x_crest)
    e = np.arange(1, 12, 2) / 2.0                 # exponents 1/2 .. 11/2
    x = x_crest[:, None]
    m = np.empty((n, 6, 6))
    m[:, 0] = 1.0
    m[:, 1] = x ** e
    m[:, 2] = e
    m[:, 3] = e * x ** (e - 1)
    # The curvature row as SAIL has it: its fifth entry is 53/4 where
    # d²/dx² x^(9/2) gives 63/4. SAIL's RAE2822 genome was fitted with it:
    # with 53/4 the base's area is 0.07756 (AeroSandbox's RAE2822: 0.07784)
    # and its surfaces stay within 0.003 of the RAE2822's, with 63/4 the
    # area is 0.0686 and the lower surface 0.016 off.
    m[:, 4] = SAIL_CURVATURE_FACTORS * x ** (e - 2)
    m[:, 5] = 0.0
    m[:, 5, 0] = 1.0
    return m


def coefficients(params) -> tuple[np.ndarray, np.ndarray]:
    """Polynomial coefficients (N, 6) of the upper surface ``z`` and of the
    flipped lower surface ``-z`` from free PARSEC parameters (N, 10)."""
    p = np.atleast_2d(np.asarray(params, dtype=np.float64))
    r_up, x_up, z_up, zxx_up, r_lo, x_lo, z_lo, zxx_lo, a_te, b_te = p.T
    n = len(p)
    zeros = np.zeros(n)
    # SAIL's right-hand sides: the lower surface is solved for -z, so its
    # trailing edge, crest height and slope change sign (solveParsec.m).
    b_up = np.stack([np.full(n, Z_TE + DZ_TE / 2), z_up, np.tan(np.radians(a_te - b_te / 2)), zeros, zxx_up,
                     np.sqrt(2 * r_up)], axis=1)
    b_lo = np.stack([np.full(n, -Z_TE + DZ_TE / 2), -z_lo, np.tan(np.radians(a_te + b_te / 2)), zeros, zxx_lo,
                     np.sqrt(2 * r_lo)], axis=1)
    a_up = np.linalg.solve(_system(x_up), b_up[..., None])[..., 0]
    a_lo = np.linalg.solve(_system(x_lo), b_lo[..., None])[..., 0]
    return a_up, a_lo


def _polyval(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Σ a_n x^(n - 1/2) for each row of ``a`` (N, 6) at the stations ``x`` (K,) → (N, K)."""
    e = np.arange(1, 12, 2) / 2.0
    return a @ (np.asarray(x, dtype=np.float64)[None, :] ** e[:, None])


def surfaces(genes, x=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(x, z_upper, z_lower)``: both surfaces' heights (N, K) at the chord
    stations ``x`` (K,), SAIL's 200 cosine-spaced ones by default."""
    x = cosspace(N_POINTS) if x is None else np.asarray(x, dtype=np.float64)
    a_up, a_lo = coefficients(physical(genes))
    return x, _polyval(a_up, x), -_polyval(a_lo, x)


def outline(x: np.ndarray, z_up: np.ndarray, z_lo: np.ndarray) -> np.ndarray:
    """Closed outlines (N, 2K - 1, 2) in Selig order: upper trailing edge →
    leading edge → lower trailing edge, the leading-edge point once."""
    n = z_up.shape[0]
    xs = np.concatenate([x[::-1], x[1:]])
    zs = np.concatenate([z_up[:, ::-1], z_lo[:, 1:]], axis=1)
    return np.stack([np.broadcast_to(xs, (n, len(xs))), zs], axis=2)


def area(coords) -> np.ndarray:
    """Enclosed area of closed outlines (N, P, 2) or (P, 2) by the shoelace
    formula (MATLAB's ``polyarea``, which SAIL's dragFit uses)."""
    c = np.asarray(coords, dtype=np.float64)
    x, y = c[..., 0], c[..., 1]
    return 0.5 * np.abs(np.sum(x * np.roll(y, -1, axis=-1) - np.roll(x, -1, axis=-1) * y, axis=-1))


def crests(x: np.ndarray, z_up: np.ndarray, z_lo: np.ndarray) -> np.ndarray:
    """The crests read back from the coordinates (N, 4): x and z of the
    upper surface's highest point, x and z of the lower surface's lowest."""
    iu, il = np.argmax(z_up, axis=1), np.argmin(z_lo, axis=1)
    rows = np.arange(z_up.shape[0])
    return np.stack([x[iu], z_up[rows, iu], x[il], z_lo[rows, il]], axis=1)


def validity(genes, x: np.ndarray, z_up: np.ndarray, z_lo: np.ndarray) -> np.ndarray:
    """SAIL's ``getValidity``: the upper surface lies above the lower one at
    every station between the edges, and each crest read back from the
    coordinates sits within :data:`CREST_TOLERANCE` (in x and in z) of its
    PARSEC target. Non-finite surfaces are invalid too."""
    p = physical(genes)
    inside = np.all(z_up[:, 1:-1] > z_lo[:, 1:-1], axis=1)
    c = crests(x, z_up, z_lo)
    targets = p[:, [1, 2, 5, 6]]
    near = np.all(np.abs(c - targets) < CREST_TOLERANCE, axis=1)
    finite = np.all(np.isfinite(z_up), axis=1) & np.all(np.isfinite(z_lo), axis=1)
    return inside & near & finite
