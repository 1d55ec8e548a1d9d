import numpy as np
import pytest

import udqd


@pytest.fixture(scope="session")
def maze():
    return udqd.Maze.multimodal()


# docs/design.md §2: centre radius and exit intervals (degrees) per ring.
RINGS = [
    (51.8, [(247.0, 293.1), (8.6, 57.7), (122.3, 170.8)]),
    (96.1, [(314.6, 340.4), (77.3, 103.3), (199.8, 225.4)]),
    (138.6, [(261.5, 279.3), (23.4, 41.2), (138.8, 156.9)]),
]


def mid_angle(interval):
    a, b = interval
    return np.deg2rad(a + ((b - a) % 360) / 2)


def polar(r, a, center=(200.0, 200.0)):
    return np.array([center[0] + r * np.cos(a), center[1] + r * np.sin(a)])


def route(exits, radii=(74.0, 117.0, 180.0), max_step_deg=40.0):
    """Way points from the centre out through ring-1 exit e1, ring-2 exit e2,
    ring-3 exit e3: radial legs through the gaps, arcs (as short chords) along
    the corridors between rings."""
    pts = []
    for k, e in enumerate(exits):
        a = mid_angle(RINGS[k][1][e - 1])
        if k > 0:
            # Walk along the corridor at radius radii[k-1] to the next gap.
            a0 = prev
            d = (a - a0 + np.pi) % (2 * np.pi) - np.pi
            n = int(np.ceil(abs(np.rad2deg(d)) / max_step_deg))
            for j in range(1, n + 1):
                pts.append(polar(radii[k - 1], a0 + d * j / n))
        pts.append(polar(radii[k], a))
        prev = a
    return np.array(pts)
