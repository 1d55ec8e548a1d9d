"""The paper's metrics on a final archive (DESIGN §7)."""

from __future__ import annotations

import numpy as np


def selection_metrics(archive, exit: int, decision=None, *, ring: int = 1) -> dict:
    """Percentages of all cells and the median drift of the elites.

    - ``correct``: cells whose elite leaves ring ``ring`` through ``exit``,
      in percent of all cells (900 for the paper's grid);
    - ``incorrect``: filled cells whose elite does not (another exit or none);
    - ``drift``: median of ``decision.drift`` over the elites (NaN without a
      decision or with an empty archive);
    - ``elites``: number of filled cells, ``cells``: cells in the grid.
    """
    d = archive.data("dict")
    cells = int(archive.cells)
    n = int(len(d["index"]))
    if "exits" not in d:
        raise ValueError("the archive has no 'exits' field")
    rings = d["exits"].shape[1] if d["exits"].ndim == 2 else 0
    if not 1 <= int(ring) <= rings:
        raise ValueError(f"ring must be between 1 and {rings} (the archive's rings), got {ring!r}")
    hit = d["exits"][:, ring - 1] == int(exit) if n else np.zeros(0, bool)
    drift = float("nan")
    if decision is not None and n:
        drift = float(np.median(decision.drift(d["solution"])))
    return {
        "correct": 100.0 * int(hit.sum()) / cells,
        "incorrect": 100.0 * int((~hit).sum()) / cells,
        "drift": drift,
        "elites": n,
        "cells": cells,
    }
