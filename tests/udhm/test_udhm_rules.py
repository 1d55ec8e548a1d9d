"""The scoring rules as registered objects: the registry, its checks, and a
rule registered from outside steering the objective through a variant that
names it, as the built-in rules do."""

import numpy as np
import pytest

from udqd import variants
from udqd.udhm import Decision, ProjectionModel, feasibility_objective, penalized_objective, rules


def test_the_built_in_rules_are_registered_in_order():
    assert rules.names()[:4] == ("weighted", "feasibility", "lexicographic", "calibrated")
    assert [rules.get(n).combination for n in rules.names()[:4]] == ["weighted", "constrained", "lexicographic",
                                                                      "constrained"]
    # Every registered variant names a registered rule.
    for name in variants.names():
        rules.get(variants.get(name).rule)


def test_registry_rejects_bad_rules():
    with pytest.raises(ValueError, match="rule must be one of .*'weighted'.*got 'nope'"):
        rules.get("nope")
    with pytest.raises(ValueError, match="exists already"):
        rules.register(rules.WeightedRule())
    with pytest.raises(TypeError, match="expected a Rule"):
        rules.register("weighted")
    with pytest.raises(ValueError, match="combination must be one of"):
        rules.Rule("x", "summed", "")
    with pytest.raises(ValueError, match="needs a name"):
        rules.Rule("", "weighted", "")
    with pytest.raises(ValueError, match="rule must be one of"):
        variants.Variant("x", penalizes=True, seeds=False, description="", rule="nope")


def _decision(variant):
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal(-1.0, 0.2, (30, 3)), rng.normal(1.0, 0.2, (30, 3))])
    coords = np.concatenate([x[:, :2] * 5.0])
    model = ProjectionModel.fit(x, coords, seed=0)
    return Decision(model=model, coords=coords, genomes=x, selected=np.arange(60) < 30, variant=variant)


def test_a_registered_rule_steers_through_its_variant():
    quarter = rules.register(rules.ThresholdRule("quarter", lambda decision: 0.25, "Deb's rule at 1/4"))
    variants.register(variants.Variant("quarter", penalizes=True, seeds=False, rule="quarter", description="1/4"))
    try:
        dec = _decision("quarter")
        assert dec.rule == "quarter" and quarter.needs_drift(dec)
        rng = np.random.default_rng(1)
        x = rng.uniform(-1.5, 1.5, (40, 3))
        f = rng.uniform(1.0, 2.0, 40)
        d = dec.drift(x)
        assert (d < 0.25).any() and (d >= 0.25).any()
        new, pen = penalized_objective(f, x, [dec])
        np.testing.assert_array_equal(new, feasibility_objective(f, d - 0.25 < 0, np.maximum(0.0, d - 0.25)))
        np.testing.assert_array_equal(pen, np.maximum(0.0, d - 0.25))
        # The same decision under Deb's rule at 1/2 scores otherwise.
        feas, _ = penalized_objective(f, x, [_decision("feasibility")])
        assert not np.array_equal(feas, new)
    finally:
        variants._VARIANTS.pop("quarter")
        rules._RULES.pop("quarter")


def test_weighted_rule_with_no_weight_leaves_the_objective():
    dec = _decision("udhm")
    dec.penalty_weight = 0.0
    assert not rules.get("weighted").needs_drift(dec)
    f = np.array([1.0, 2.0, 3.0])
    new, pen = penalized_objective(f, dec.genomes[:3], [dec])
    np.testing.assert_array_equal(new, f)
    np.testing.assert_array_equal(pen, 0.0)
