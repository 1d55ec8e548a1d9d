"""Simulated users: rules that stand in for a designer's selection."""

from __future__ import annotations

import numpy as np


class ExitSelector:
    """Select the elites whose ring-``ring`` exit equals ``exit`` (the paper's
    simulated user: ring 1, exit 1, 2 or 3).

    ``mask = ExitSelector(1)(session.archive)`` gives a boolean mask over the
    archive's elites in ``archive.data()`` order.
    """

    def __init__(self, exit: int, ring: int = 1):
        if int(exit) < 1:
            raise ValueError(f"exit must be 1 or more, got {exit!r}")
        if int(ring) < 1:
            raise ValueError(f"ring must be 1 or more, got {ring!r}")
        self.exit, self.ring = int(exit), int(ring)

    def __call__(self, archive) -> np.ndarray:
        if "exits" not in archive.extra_fields:
            raise ValueError("the archive has no 'exits' field: ExitSelector needs a maze task")
        exits = archive.data("dict", fields=["exits"])["exits"]
        if exits.ndim != 2 or exits.shape[1] < self.ring:
            raise ValueError(f"the archive's exits have {exits.shape[-1] if exits.ndim == 2 else 0} rings, need ring {self.ring}")
        return exits[:, self.ring - 1] == self.exit

    def __repr__(self) -> str:
        return f"ExitSelector(exit={self.exit}, ring={self.ring})"
