"""The mutation-distance sweep (paper Fig. 9): correct %, incorrect % and
drift against the continuation's mutation distance for UDHM, seeding and
combined; the no-selection baseline (variant ``none`` at the task's paper
mutation rate) as a line; medians with 25/75 % percentiles over the 18 runs;
a two-sample KS test between combined and seeding at each distance.

The x-axis values are the authors' (``analysisMutrate.m``); Table 1's four
distances per task are among them, so in one output folder Table 1's runs
are reused here.
"""

from __future__ import annotations

from .runs import RunSpec, budget, check_replicates, check_task, paper_settings
from .stats import ks_table
from .table1 import per_distance

#: The authors' mutation distances (σ / gene range).
RATES = {
    "planning": (1e-4, 5e-4, 1e-3, 5e-3, 1e-2, 1.5e-2, 2e-2, 5e-2, 8e-2),
    "control": (1e-5, 1e-4, 1e-3, 1e-2, 2e-2, 5e-2, 0.1, 0.2),
}
VARIANTS = ("udhm", "seeding", "combined")


def specs(task: str, replicates=6, *, exits=(1, 2, 3), rates=None, quick=False, generations=None,
          generations_after=None, penalty_weight=None, seed=0, exit_rule="crossing"):
    """The sweep's runs for one task, the baseline's included."""
    name = check_task(task)
    g, a = budget(name, quick=quick, generations=generations, generations_after=generations_after)
    p = paper_settings(name)
    w = p.penalty_weight if penalty_weight is None else float(penalty_weight)
    rates = RATES[name] if rates is None else tuple(rates)
    out = []
    for r in check_replicates(replicates):
        for e in exits:
            out.append(RunSpec(name, r, e, "none", g, a, p.mutation_rate, w, seed=seed, exit_rule=exit_rule))
            out += [RunSpec(name, r, e, v, g, a, rate, w, seed=seed, exit_rule=exit_rule)
                    for rate in rates for v in VARIANTS]
    return out


def summarize(df):
    """(per-distance medians and percentiles of the three variants,
    baseline medians per task, KS tests combined vs seeding)."""
    sel = df[df["variant"].isin(VARIANTS)]
    return per_distance(sel), per_distance(df[df["variant"] == "none"]), ks_table(sel)
