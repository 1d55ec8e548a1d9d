"""The paper's metrics on a final archive (docs/design.md §7), for any task.

"Correct" elites are those that match the selection: a user-supplied
selector (``selector(archive) -> bool mask``, see :mod:`udqd.users`); for the
maze tasks the paper's selector is the ring-1 exit (pass the exit number).
"""

from __future__ import annotations

import numpy as np

from .users import as_selector


def selection_metrics(archive, matches, decision=None, *, ring: int = 1) -> dict:
    """Percentages of all cells and the median drift of the elites.

    Args:
        archive: any udqd archive.
        matches: a selector (``archive -> bool mask``, e.g.
            :class:`~udqd.users.Where`) or, for the maze tasks, an exit
            number (the elites leaving ring ``ring`` through it).
        decision: a :class:`~udqd.Decision` whose drift to report.

    Returns:
        ``correct``: cells whose elite matches, in percent of all cells (900
        for the paper's grid); ``incorrect``: filled cells whose elite does
        not; ``drift``: median of ``decision.drift`` over the elites (NaN
        without a decision or with an empty archive); ``elites``: filled
        cells; ``cells``: cells of the archive.
    """
    selector = as_selector(matches, ring)
    cells = int(archive.cells)
    n = len(archive)
    hit = np.asarray(selector(archive), dtype=bool) if n else np.zeros(0, bool)
    drift = float("nan")
    if decision is not None and n:
        from .udhm import archive_drift  # genome or behaviour space, as the decision's

        drift = float(np.median(archive_drift(decision, archive)))
    return {
        "correct": 100.0 * int(hit.sum()) / cells,
        "incorrect": 100.0 * int((~hit).sum()) / cells,
        "drift": drift,
        "elites": n,
        "cells": cells,
    }
