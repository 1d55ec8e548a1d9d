"""The objective adjusted by a chain of decisions (docs/design.md §6 step 5):
each active decision's scoring rule (:mod:`udqd.udhm.rules`) gives its
term, and the terms are combined by the rules' combinations in order."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .._checks import float_array
from . import rules
from .decision import Decision
from .rules import FEASIBLE_DRIFT, feasibility_objective, lexicographic_objective

__all__ = ["penalized_objective"]


def penalized_objective(objective, solutions, decisions: Sequence[Decision], *, minimize: bool = True,
                        descriptors=None, with_rejected: bool = False):
    """The objective adjusted by the chained decisions (docs/design.md §6 step 5);
    each decision's rule (:func:`udqd.udhm.rules.get`, named by its variant) says how its
    drift counts.

    **Weighted** decisions (variants ``"udhm"``, ``"combined"``): penalty
    p(x) = Σ_i w_i · d_i(x) over the active ones, with w_i each decision's
    ``penalty_weight``; then

        minimised: f'(x) = f(x) · (1 + p(x)),   maximised: f'(x) = f(x) · (1 − p(x)).

    With one weight w for all decisions this is docs/design.md's f·(1 ± w·Σ d_i) and,
    for one decision, the paper's f·(1 − w_p·d). The scaling assumes f ≥ 0
    (as in the paper's tasks); for a negative f it rewards drift.

    **Weight-free** decisions (rule ``"feasibility"``): x is feasible when
    it is nearer every such decision's selection than its deselection
    (worst d_j(x) < ½); the objective becomes
    :func:`~udqd.udhm.rules.feasibility_objective` of f' (feasible beats infeasible, among
    feasible the better f', among infeasible the smaller violation
    Σ_j max(0, d_j − ½)). **Calibrated** decisions (rule ``"calibrated"``)
    join the same rule with their own threshold τ_j
    (:meth:`Decision.held_out_drift`) in place of ½.

    **Lexicographic** decisions (rule ``"lexicographic"``): the worst drift
    over such decisions orders the candidates first, f' only breaks ties
    (:func:`~udqd.udhm.rules.lexicographic_objective`; the limit w → ∞ of the weighted
    rule).

    **Gated** decisions (:attr:`Decision.gate`) also reject x when
    d(x) ≥ ½: such a candidate is not to be inserted at all.

    Retracting a decision (``active = False``) removes its term.
    ``descriptors`` (k, D): the solutions' behaviour descriptors, for
    behaviour-space decisions (else they describe the genomes themselves).
    Returns ``(new_objective (k,), penalty (k,))``, penalty = p + violation
    (+ the lexicographic worst drift);
    with ``with_rejected``, also the (k,) mask of the gated-out solutions.
    """
    f = float_array(objective, "objective", ndim=1)
    k = f.shape[0]
    x = np.asarray(solutions)
    if x.ndim != 2 or x.shape[0] != k:
        raise ValueError(f"solutions must have shape ({k}, n) to match objective, got {x.shape}")
    p = np.zeros(k)
    worst, violation = None, np.zeros(k)  # Deb: the worst margin (feasible < 0), summed excess
    first = None  # the worst term of the lexicographic decisions
    rejected = np.zeros(k, dtype=bool)
    for dec in decisions:
        if not isinstance(dec, Decision):
            raise TypeError(f"decisions must be Decision objects, got {type(dec).__name__}")
        if not (dec.penalizes and k):
            continue
        rule = rules.get(dec.rule)
        d = dec.drift(x, descriptors=descriptors) if rule.needs_drift(dec) or dec.gate else None
        if d is not None:
            t = rule.term(dec, d)
            if rule.combination == "weighted":
                p += t
            elif rule.combination == "constrained":
                worst = t if worst is None else np.maximum(worst, t)
                violation += np.maximum(0.0, t)
            else:
                first = t if first is None else np.maximum(first, t)
        if dec.gate:
            rejected |= ~(d < FEASIBLE_DRIFT)
    new = f * (1.0 + p) if minimize else f * (1.0 - p)
    if worst is not None:
        new = feasibility_objective(new, worst < 0.0, violation, minimize=minimize)
    if first is not None:
        new = lexicographic_objective(new, first, minimize=minimize)
        violation = violation + first
    if with_rejected:
        return new, p + violation, rejected
    return new, p + violation
