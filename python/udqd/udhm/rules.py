"""How a decision's drift d(x) steers the search: the scoring rules, one
registered object each (as the variants are, :mod:`udqd.variants`; each
variant names its rule), and the numbers the weight-free rules give the
archive to compare (docs/design.md §6 step 5 and §8; a chain of decisions
combines its rules in :func:`udqd.udhm.penalty.penalized_objective`).

A rule turns one decision's drift of a batch into a *term*, and says which
of three combinations the term joins (:data:`COMBINATIONS`, applied in this
order over the active decisions of a chain):

* ``"weighted"``: the terms add to a penalty p and f' = f·(1 ± p) (the
  paper's rule, :class:`WeightedRule`);
* ``"constrained"``: each term is a margin, feasible below 0: Deb's
  constrained domination on the worst margin, the violation the summed
  excess (:class:`ThresholdRule`, :func:`feasibility_objective`);
* ``"lexicographic"``: the worst term first, f' only among equal ones
  (:class:`LexicographicRule`, :func:`lexicographic_objective`).

A new rule is a :class:`Rule` with its term, passed to :func:`register`;
a variant then names it (``Variant(..., rule=NAME)``, docs/design.md §9).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .._checks import float_array

__all__ = ["COMBINATIONS", "DRIFT_RESOLUTION", "FEASIBLE_DRIFT", "LexicographicRule", "Rule", "ThresholdRule",
           "WeightedRule", "feasibility_objective", "get", "lexicographic_objective", "names", "register"]

#: Drift below this is feasible for the weight-free rule: nearer the
#: selection than the deselection (and what a gate lets in).
FEASIBLE_DRIFT = 0.5
#: How the terms of a chain's rules are combined, in the order applied.
COMBINATIONS = ("weighted", "constrained", "lexicographic")


class Rule:
    """A scoring rule: what one decision's drift ``d`` (k,) of a batch
    contributes (:meth:`term`), and the :data:`COMBINATIONS` entry it joins.

    Attributes:
        name: the name variants give (``Variant(rule=name)``).
        combination: ``"weighted"``, ``"constrained"`` or ``"lexicographic"``.
        description: one line for the docs and help texts.
    """

    def __init__(self, name: str, combination: str, description: str):
        if not isinstance(name, str) or not name:
            raise ValueError(f"a rule needs a name, got {name!r}")
        if combination not in COMBINATIONS:
            raise ValueError(f"combination must be one of {COMBINATIONS}, got {combination!r}")
        self.name, self.combination, self.description = name, combination, description

    def needs_drift(self, decision) -> bool:
        """Whether :meth:`term` reads the drift (else it is not computed,
        unless the decision gates)."""
        return True

    def term(self, decision, drift: np.ndarray) -> np.ndarray:
        """The decision's term for a batch whose drift is ``drift``."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, combination={self.combination!r})"


class WeightedRule(Rule):
    """The paper's penalty: the term w·d, w the decision's ``penalty_weight``."""

    def __init__(self, name: str = "weighted", description: str = "the paper's penalty f·(1 ± w_p·drift)"):
        super().__init__(name, "weighted", description)

    def needs_drift(self, decision) -> bool:
        return decision.penalty_weight != 0.0

    def term(self, decision, drift):
        return decision.penalty_weight * drift


class ThresholdRule(Rule):
    """Deb's rule on d < τ: the margin d − τ, τ = ``threshold(decision)``."""

    def __init__(self, name: str, threshold: Callable[[object], float], description: str):
        super().__init__(name, "constrained", description)
        self.threshold = threshold

    def term(self, decision, drift):
        return drift - self.threshold(decision)


class LexicographicRule(Rule):
    """The drift first: the term is the drift itself."""

    def __init__(self, name: str = "lexicographic",
                 description: str = "the lower drift wins, the objective only breaks ties"):
        super().__init__(name, "lexicographic", description)

    def term(self, decision, drift):
        return drift


_RULES: dict[str, Rule] = {}


def register(rule: Rule, *, replace: bool = False) -> Rule:
    """Add a rule (``replace=True`` to redefine one)."""
    if not isinstance(rule, Rule):
        raise TypeError(f"expected a Rule, got {type(rule).__name__}")
    if rule.name in _RULES and not replace:
        raise ValueError(f"rule {rule.name!r} exists already (pass replace=True)")
    _RULES[rule.name] = rule
    return rule


def get(name: str) -> Rule:
    """The rule called ``name``; ValueError names the known ones."""
    try:
        return _RULES[name]
    except (KeyError, TypeError):
        raise ValueError(f"rule must be one of {names()}, got {name!r}") from None


def names() -> tuple[str, ...]:
    """The rules' names, in registration order."""
    return tuple(_RULES)


register(WeightedRule())
register(ThresholdRule("feasibility", lambda decision: FEASIBLE_DRIFT,
                       "weight-free: Deb's rule, drift < 1/2 is feasible"))
register(LexicographicRule())
register(ThresholdRule("calibrated", lambda decision: decision.held_out_drift(),
                       "weight-free: Deb's rule, drift below the model's held-out drift is feasible"))
# The Pareto variants' rule: per-cell fronts of (objective, drift) decide
# the cells (udqd.pareto); the objective the session re-scores with is
# penalised as by the weighted rule.
register(WeightedRule("pareto", "per cell the non-dominated set of (objective, drift) (udqd.pareto)"))


def _squash(f: np.ndarray) -> np.ndarray:
    """A strictly increasing map of the reals onto (−1, 1): t/(1 + |t|) with
    t = sign(f)·log(1 + |f|). The log keeps the relative resolution about
    1e-16·(1 + |t|)² (≈ 1e-14 at |f| = 4000, ≈ 5e-11 at the largest
    double), where f/(1 + |f|) alone would lose it as |f|² grows."""
    t = np.sign(f) * np.log1p(np.abs(f))
    return t / (1.0 + np.abs(t))


def feasibility_objective(objective, feasible, violation, *, minimize: bool = True) -> np.ndarray:
    """Deb's constrained-domination rule as one number the archive compares
    (Deb 2000, "An efficient constraint handling method for genetic
    algorithms"): no weight to tune.

    A feasible solution gets a strictly monotone squash of its objective into
    (−1, 1) (:func:`_squash`: the better objective stays the better number);
    an infeasible one gets 2 + violation (minimised) or −2 − violation
    (maximised), beyond every feasible value. So within a cell a feasible
    elite beats an infeasible one, two feasible ones compare by objective,
    two infeasible ones by violation (the smaller wins); equal inputs give
    equal numbers (a tie keeps the incumbent, as for any objective).
    """
    f = float_array(objective, "objective", ndim=1)
    ok = np.asarray(feasible, dtype=bool)
    v = float_array(violation, "violation", ndim=1)
    if ok.shape != f.shape or v.shape != f.shape:
        raise ValueError(f"feasible and violation must have shape {f.shape}, got {ok.shape} and {v.shape}")
    bad = 2.0 + v
    return np.where(ok, _squash(f), bad if minimize else -bad)


#: The lexicographic rule's drift resolution: drifts closer than this tie,
#: and the objective decides (far below what the model can tell apart).
DRIFT_RESOLUTION = 2.0 ** -24


def lexicographic_objective(objective, drift, *, minimize: bool = True) -> np.ndarray:
    """The drift first, the objective second, as one number the archive
    compares: a lexicographic order of (drift, objective), which needs no
    weight (the weighted rule's limit as w_p → ∞).

    The drift (in [0, 1]) is rounded down to :data:`DRIFT_RESOLUTION`; the
    objective's squash (:func:`_squash`) fills the interval below the next
    step, so a lower drift always wins and equal drifts compare by
    objective. Minimised: level + step·u, maximised: −level + step·u, with
    u ∈ [0, 1) increasing with the objective (in ties the objective is told
    apart to about 1e-4 at |f| = 400, 0.05 at |f| = 1e5)."""
    f = float_array(objective, "objective", ndim=1)
    d = float_array(drift, "drift", ndim=1)
    if d.shape != f.shape:
        raise ValueError(f"drift must have shape {f.shape}, got {d.shape}")
    level = np.floor(np.clip(d, 0.0, 1.0) / DRIFT_RESOLUTION) * DRIFT_RESOLUTION
    # u in [0, 1): 0.5·(1 + squash) lies in (0, 1); scaled below 1 so the
    # step is never reached by rounding.
    u = 0.5 * (1.0 + _squash(f)) * (1.0 - 2.0 ** -20)
    return level + DRIFT_RESOLUTION * u if minimize else -level + DRIFT_RESOLUTION * u
