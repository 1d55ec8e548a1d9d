"""Selections: which elites "match the selection".

A selector is any callable ``selector(archive) -> bool mask`` over the
archive's elites in ``archive.data()`` order; metrics and figures take one.
:class:`ExitSelector` is the paper's simulated user for the maze tasks (ring
exits); :class:`Where` wraps a predicate over the elites' data for any task;
:class:`Mask` is a fixed hand selection, and :class:`LikeSelection` what a
decision's model counts as like it.
"""

from __future__ import annotations

from typing import Callable, Protocol, runtime_checkable

import numpy as np

__all__ = ["AboveQuantile", "ExitSelector", "LikeSelection", "Mask", "Selector", "Where", "as_selector",
           "check_mask"]


@runtime_checkable
class Selector(Protocol):
    """``selector(archive)`` → bool (elites,) mask; ``label`` names the
    selection in pictures and tables."""

    label: str

    def __call__(self, archive) -> np.ndarray: ...


def check_mask(mask, n: int, name: str = "mask") -> np.ndarray:
    """``mask`` as a bool (n,) array (0/1 accepted)."""
    m = np.asarray(mask)
    if m.shape != (n,):
        raise ValueError(f"{name} must have one entry per elite ({n},), got shape {m.shape}")
    if m.dtype != bool:
        if m.dtype.kind not in "biuf" or not np.all(np.isin(m, (0, 1))):
            raise ValueError(f"{name} must be boolean (or 0/1)")
        m = m.astype(bool)
    return m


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
        self.label = f"exit {self.exit}" if self.ring == 1 else f"ring {self.ring} exit {self.exit}"

    def __call__(self, archive) -> np.ndarray:
        if "exits" not in archive.extra_fields:
            raise ValueError("the archive has no 'exits' field: ExitSelector needs a maze task")
        exits = archive.data("dict", fields=["exits"])["exits"]
        if exits.ndim != 2 or exits.shape[1] < self.ring:
            rings = exits.shape[-1] if exits.ndim == 2 else 0
            raise ValueError(f"ring must be between 1 and {rings} (the archive's rings), got {self.ring}")
        return exits[:, self.ring - 1] == self.exit

    def __repr__(self) -> str:
        return f"ExitSelector(exit={self.exit}, ring={self.ring})"


class Where:
    """A selection by a predicate over the elites' data:
    ``Where(lambda d: d["measures"][:, 0] > 0.5, "right half")``;
    ``fn(archive.data("dict"))`` must return one bool per elite."""

    def __init__(self, fn: Callable[[dict], np.ndarray], label: str = "selection"):
        if not callable(fn):
            raise TypeError("Where needs a callable predicate")
        self.fn, self.label = fn, str(label)

    def __call__(self, archive) -> np.ndarray:
        d = archive.data("dict")
        return check_mask(self.fn(d), len(d["index"]), "the predicate's result")

    def __repr__(self) -> str:
        return f"Where({self.label!r})"


class Mask:
    """A fixed hand selection: a bool mask over the elites of one archive
    state (e.g. loaded from a ``.npy`` file); applied to an archive with
    another number of elites it raises."""

    def __init__(self, mask, label: str = "hand selection"):
        self.mask = np.asarray(mask)
        self.label = str(label)

    def __call__(self, archive) -> np.ndarray:
        return check_mask(self.mask, len(archive))

    def __repr__(self) -> str:
        return f"Mask({int(np.sum(self.mask))} of {len(self.mask)}, {self.label!r})"


class AboveQuantile:
    """Select the elites whose value of a property is in the archive's upper
    share: ``AboveQuantile("solution", 0.0, 2 / 3)`` selects the elites whose
    gene 0 is at or above the 2/3 quantile of the archive's (the upper
    third), the airfoil task's simulated designer (a nose radius, which is
    not a measure).

    The threshold is fixed by the first archive it sees (the one the user
    selects from), or given as ``threshold``, so that applied to a later
    archive the same rule decides what "matches the selection" (the
    correct % of the metrics). ``field``: an archive field;
    ``column``: its column, for a field with several (None for one).
    """

    def __init__(self, field: str, column: int | None = None, quantile: float = 2 / 3, *,
                 threshold: float | None = None, label: str | None = None):
        if not 0 <= float(quantile) <= 1:
            raise ValueError(f"quantile must be in [0, 1], got {quantile!r}")
        if threshold is not None and not np.isfinite(threshold):
            raise ValueError(f"threshold must be finite, got {threshold!r}")
        self.field, self.column, self.quantile = str(field), column, float(quantile)
        self.threshold = None if threshold is None else float(threshold)
        name = self.field if column is None else f"{self.field}[{int(column)}]"
        self.label = label or f"{name} in the upper {1 - self.quantile:.0%}"

    def values(self, archive) -> np.ndarray:
        """The property of each elite (elites,)."""
        if self.field not in ("solution", "objective", "measures") and self.field not in archive.extra_fields:
            raise ValueError(f"the archive has no field {self.field!r}")
        d = archive.data("dict", fields=[self.field])
        v = np.asarray(d[self.field], dtype=np.float64)
        if self.column is not None:
            if v.ndim != 2 or not 0 <= int(self.column) < v.shape[1]:
                raise ValueError(f"field {self.field!r} has no column {self.column!r} (shape {v.shape})")
            v = v[:, int(self.column)]
        elif v.ndim != 1:
            raise ValueError(f"field {self.field!r} has {v.shape[1]} columns: name one (column=...)")
        return v

    def __call__(self, archive) -> np.ndarray:
        v = self.values(archive)
        if self.threshold is None:
            if len(v) == 0:
                return np.zeros(0, bool)
            self.threshold = float(np.quantile(v, self.quantile))
        return v >= self.threshold

    def __repr__(self) -> str:
        return f"AboveQuantile({self.field!r}, column={self.column!r}, quantile={self.quantile}, " \
               f"threshold={self.threshold!r})"


class LikeSelection:
    """The elites a decision's model places nearer its selected than its
    deselected elites (drift below ``threshold``): "matches the selection"
    for any archive, e.g. to measure a hand selection after the search went
    on. On the decision's own elites it is the selection itself."""

    def __init__(self, decision, label: str = "like the selection", threshold: float = 0.5):
        self.decision, self.label, self.threshold = decision, str(label), float(threshold)

    def __call__(self, archive) -> np.ndarray:
        from .udhm import archive_drift  # genome or behaviour space, as the decision's

        return archive_drift(self.decision, archive, exact_members=True) < self.threshold

    def __repr__(self) -> str:
        return f"LikeSelection({self.label!r}, threshold={self.threshold})"


def as_selector(matches, ring: int = 1) -> Selector:
    """A selector from a selector, a plain callable, or an exit number (→
    :class:`ExitSelector`, the maze tasks' predicate)."""
    if isinstance(matches, (bool, np.bool_)):
        raise TypeError("a selection is a selector or an exit number, not a bool")
    if isinstance(matches, (int, np.integer)):
        return ExitSelector(int(matches), ring)
    if not callable(matches):
        raise TypeError(f"a selection must be callable (archive -> mask) or an exit number, got {matches!r}")
    return matches if hasattr(matches, "label") else _Labelled(matches)


class _Labelled:
    """A plain ``fn(archive) -> mask`` with a label and the mask checked."""

    def __init__(self, fn):
        self.fn, self.label = fn, getattr(fn, "__name__", "selection")

    def __call__(self, archive) -> np.ndarray:
        return check_mask(self.fn(archive), len(archive), "the selection")
