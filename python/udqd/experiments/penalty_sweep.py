"""The penalty-weight sweep (paper Fig. 8): UDHM runs at mutation distance
5 % for every task (paper §4.3), six replicates per weight, against the
runs with w_p = 0 of the same replicate: the percentage-point change of
correct and incorrect cells and the drift.

The weight grid is the authors' (``parweightComparisons.m``), which
contains 0, 10 (planning's chosen weight) and 200 (control's). Each
replicate selects one exit (their runs had one selection per start angle):
replicate r selects exit 1 + r mod 3, so six replicates select each exit
twice.
"""

from __future__ import annotations

import numpy as np

from .runs import RunSpec, budget, check_replicates, check_task
from .stats import quantiles

WEIGHTS = (0.0, 0.5, 1.0, 2.5, 5.0, 10.0, 25.0, 50.0, 75.0, 100.0, 150.0, 200.0, 250.0, 500.0)
QUICK_WEIGHTS = (0.0, 10.0, 200.0)
#: "UDQD with a mutation distance of 5 % of the range of the genes" (§4.3).
MUTATION_RATE = 0.05
VARIANT = "udhm"


def exit_of(replicate: int, task: str = "planning") -> int:
    """The selection replicate r makes: exit 1 + r mod 3 in the maze tasks,
    the airfoil task's one rule."""
    from .selections import exits

    choices = exits(task)
    return choices[int(replicate) % len(choices)]


def specs(task: str, replicates=6, *, weights=None, quick=False, generations=None, generations_after=None,
          mutation_rate=MUTATION_RATE, seed=0, exit_rule="crossing"):
    """The sweep's runs for one task."""
    name = check_task(task)
    g, a = budget(name, quick=quick, generations=generations, generations_after=generations_after)
    weights = (QUICK_WEIGHTS if quick else WEIGHTS) if weights is None else tuple(float(w) for w in weights)
    if 0.0 not in weights:
        raise ValueError("the weights must contain 0 (the baseline)")
    return [RunSpec(name, r, exit_of(r, name), VARIANT, g, a, mutation_rate, w, seed=seed, exit_rule=exit_rule)
            for r in check_replicates(replicates) for w in weights]


def changes(df):
    """Per run: percentage-point change of correct and incorrect and the
    change of drift against the w_p = 0 run of the same task and replicate
    (``d_correct``, ``d_incorrect``, ``d_drift``)."""
    base = df[df["penalty_weight"] == 0].set_index(["task", "replicate"])
    out = df.copy()
    idx = list(zip(out["task"], out["replicate"]))
    for m in ("correct", "incorrect", "drift"):
        ref = np.array([base[m].get(i, np.nan) for i in idx], dtype=float)
        out[f"d_{m}"] = out[m].to_numpy(dtype=float) - ref
    return out


def summarize(df):
    """Median, 25 % and 75 % per task and weight of the changes and of the
    drift itself."""
    import pandas as pd

    ch = changes(df)
    rows = []
    for (task, w), g in ch.groupby(["task", "penalty_weight"], sort=True):
        row = {"task": task, "penalty_weight": w, "runs": len(g)}
        for m in ("d_correct", "d_incorrect", "drift"):
            row[m], row[f"{m} 25%"], row[f"{m} 75%"] = quantiles(g[m])
            row[f"{m} mean"] = float(np.nanmean(g[m])) if g[m].notna().any() else np.nan
        rows.append(row)
    return pd.DataFrame(rows)
