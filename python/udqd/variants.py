"""What each way of acting on a selection does (paper Table 1's variants).

One definition per variant: does the drift steer the search (and by which
scoring rule, :mod:`udqd.udhm.rules`: the paper's weighted penalty, or a
weight-free one), does it seed the archive with the selection? The session, the CLI and the
experiments read these; a new variant is one :func:`register` call (see
docs/design.md, "Where to extend").
"""

from __future__ import annotations

from dataclasses import dataclass

from .udhm import rules as _rules

__all__ = ["PAPER_VARIANTS", "Variant", "get", "names", "penalising", "register"]

#: The paper's four variants (Table 1's columns).
PAPER_VARIANTS = ("none", "udhm", "seeding", "combined")


@dataclass(frozen=True)
class Variant:
    """A selection variant.

    Attributes:
        name: its name (``--variant NAME``).
        penalizes: the drift steers the search (by ``rule``).
        seeds: the archive is replaced by the selected elites.
        description: one line for the help texts.
        rule: the name of a scoring rule (:mod:`udqd.udhm.rules`):
            ``"weighted"`` (the paper's penalty f·(1 ± w_p·drift)), or
            weight-free ``"feasibility"`` (Deb's rule, drift < ½ is
            feasible; among feasible the better raw objective, among
            infeasible the lower drift), ``"lexicographic"`` (the lower
            drift first, the objective only among equal drifts: the
            weighted rule's limit w_p → ∞), ``"calibrated"`` (Deb's rule
            with the model's own threshold, the selected elites' median
            held-out drift), ``"pareto"`` (per-cell fronts of objective
            and drift, :mod:`udqd.pareto`), or one registered later. Only
            read when ``penalizes``.
        gate: a candidate nearer the deselection than the selection
            (drift ≥ ½) never enters the archive, not even an empty cell
            (the "death penalty" of constrained optimisation). The elites
            already there stay until a candidate takes their cell. Needs
            ``penalizes``.
    """

    name: str
    penalizes: bool
    seeds: bool
    description: str
    rule: str = "weighted"
    gate: bool = False

    def __post_init__(self):
        _rules.get(self.rule)  # ValueError naming the known rules
        if self.gate and not self.penalizes:
            raise ValueError("a gate needs a drift: set penalizes=True")


_VARIANTS: dict[str, Variant] = {}


def register(variant: Variant, *, replace: bool = False) -> Variant:
    """Add a variant (``replace=True`` to redefine one)."""
    if not isinstance(variant, Variant):
        raise TypeError(f"expected a Variant, got {type(variant).__name__}")
    if variant.name in _VARIANTS and not replace:
        raise ValueError(f"variant {variant.name!r} exists already (pass replace=True)")
    _VARIANTS[variant.name] = variant
    return variant


def get(name: str) -> Variant:
    """The variant called ``name``; ValueError names the known ones."""
    try:
        return _VARIANTS[name]
    except (KeyError, TypeError):
        raise ValueError(f"variant must be one of {names()}, got {name!r}") from None


def names() -> tuple[str, ...]:
    """The variants' names, in registration order."""
    return tuple(_VARIANTS)


def penalising() -> tuple[str, ...]:
    """Names of the variants that add the drift penalty."""
    return tuple(v.name for v in _VARIANTS.values() if v.penalizes)


register(Variant("none", penalizes=False, seeds=False, description="record the selection only (baseline)"))
register(Variant("udhm", penalizes=True, seeds=False, description="drift penalty from the selection model"))
register(Variant("seeding", penalizes=False, seeds=True, description="continue from the selected elites only"))
register(Variant("combined", penalizes=True, seeds=True, description="drift penalty and seeding"))
# The weight-free rules, each alone and with seeding (docs/design.md §8).
for _name, _rule, _alone, _seeded in (
        ("feasibility", "feasibility", "weight-free: elites nearer the selection (drift < 1/2) beat the others",
         "weight-free feasibility rule and seeding"),
        ("drift-first", "lexicographic", "weight-free: the lower drift wins, the objective only breaks ties",
         "weight-free drift-first rule and seeding"),
        ("calibrated", "calibrated",
         "weight-free: elites as near the selection as a held-out selected elite beat the others",
         "weight-free calibrated feasibility rule and seeding")):
    register(Variant(_name, penalizes=True, seeds=False, rule=_rule, description=_alone))
    register(Variant(f"combined-{_name}", penalizes=True, seeds=True, rule=_rule, description=_seeded))
# Gated: in the paper's combined variant the control task's incorrect elites
# fill cells no child of the selection reaches, although the behaviour model
# gives them a median drift of 0.68-0.91 (a penalty only orders a cell's
# candidates); the gate keeps them out (docs/design.md §8).
register(Variant("strict", penalizes=True, seeds=False, rule="feasibility", gate=True,
                 description="weight-free; only candidates nearer the selection (drift < 1/2) enter"))
register(Variant("combined-strict", penalizes=True, seeds=True, rule="feasibility", gate=True,
                 description="seeding; only candidates nearer the selection enter, weight-free"))
register(Variant("combined-gated", penalizes=True, seeds=True, gate=True,
                 description="drift penalty and seeding; only candidates nearer the selection enter"))
# Multi-objective cells (MOME): objective and drift kept apart (udqd.pareto).
register(Variant("pareto", penalizes=True, seeds=False, rule="pareto",
                 description="per cell the Pareto front of (objective, drift); the archive shows its least-drift member"))
register(Variant("combined-pareto", penalizes=True, seeds=True, rule="pareto",
                 description="seeding; per cell the Pareto front of (objective, drift)"))
