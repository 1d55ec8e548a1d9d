"""Beyond the paper (docs/design.md §8): the selection model on behaviour,
and a penalty with no weight to tune, compared in the paper's protocol.

Per task, 6 replicates × 3 selected exits, each continued under the
combined variant (drift steering + seeding) in twelve ways: the model fit on
the **genome** (the paper) or on the **behaviour** descriptor (the path or
trajectory resampled to 32 points), × the paper's **weighted** penalty
f·(1 + w_p·d) or the **weight-free** feasibility rule (variant
``combined-feasibility``: d < ½ is feasible, feasible beats infeasible),
each without or with the **gate** (variants ``combined-gated`` and
``combined-strict``: a candidate with d ≥ ½ never enters the archive), and
the weight-free **drift-first** rule (variant ``combined-drift-first``: the
lower drift wins, the objective breaks ties; the weighted rule's limit
w_p → ∞), and the weight-free **calibrated** rule (variant
``combined-calibrated``: Deb's rule with the model's own threshold, the
selection's held-out drift); ``--variants`` and ``--spaces`` pick a subset.
At each of the paper's four mutation distances of the continuation
(Table 1's); reported in Table 1's two aggregations beside the paper's
combined figures, and as correct/incorrect against the mutation distance.

The genome/weighted runs are Table 1's combined runs (same keys), so in one
output folder they are shared with ``udqd experiment table1``.
"""

from __future__ import annotations

import numpy as np

from .runs import RunSpec, budget, check_replicates, check_task, paper_settings
from .stats import METRICS, quantiles
from .table1 import DISTANCES, PAPER_TABLE1, SINGLE_DISTANCE

#: The ways to act on a selection compared here: (space, variant).
COMBINATIONS = (
    ("genome", "combined"),
    ("behaviour", "combined"),
    ("genome", "combined-feasibility"),
    ("behaviour", "combined-feasibility"),
    ("genome", "combined-gated"),
    ("behaviour", "combined-gated"),
    ("genome", "combined-strict"),
    ("behaviour", "combined-strict"),
    ("genome", "combined-drift-first"),
    ("behaviour", "combined-drift-first"),
    ("genome", "combined-calibrated"),
    ("behaviour", "combined-calibrated"),
)
#: The combined variants compared (``--variants``), in COMBINATIONS' order.
VARIANTS = tuple(dict.fromkeys(v for _, v in COMBINATIONS))
#: Column titles of the combinations.
TITLES = {
    ("genome", "combined"): "genome, weighted",
    ("behaviour", "combined"): "behaviour, weighted",
    ("genome", "combined-feasibility"): "genome, weight-free",
    ("behaviour", "combined-feasibility"): "behaviour, weight-free",
    ("genome", "combined-gated"): "genome, weighted + gate",
    ("behaviour", "combined-gated"): "behaviour, weighted + gate",
    ("genome", "combined-strict"): "genome, weight-free + gate",
    ("behaviour", "combined-strict"): "behaviour, weight-free + gate",
    ("genome", "combined-drift-first"): "genome, drift-first",
    ("behaviour", "combined-drift-first"): "behaviour, drift-first",
    ("genome", "combined-calibrated"): "genome, calibrated",
    ("behaviour", "combined-calibrated"): "behaviour, calibrated",
}
AGGREGATIONS = ("paper", "single")


def label(space: str, variant: str) -> str:
    """A combination's column title."""
    return TITLES.get((space, variant), f"{space}, {variant}")


def choose(variants=None, spaces=None) -> tuple:
    """The combinations of ``variants`` (default :data:`VARIANTS`) and
    ``spaces`` (default both), in :data:`COMBINATIONS`' order."""
    from ..udhm import SPACES

    variants = VARIANTS if variants is None else tuple(variants)
    spaces = SPACES if spaces is None else tuple(spaces)
    for v in variants:
        if v not in VARIANTS:
            raise ValueError(f"variants must be among {VARIANTS}, got {v!r}")
    for sp in spaces:
        if sp not in SPACES:
            raise ValueError(f"spaces must be among {SPACES}, got {sp!r}")
    out = tuple(c for c in COMBINATIONS if c[0] in spaces and c[1] in variants)
    if not out:
        raise ValueError("no combination to run: give at least one variant and one space")
    return out


def specs(task: str, replicates=6, *, exits=(1, 2, 3), combinations=COMBINATIONS, distances=None, quick=False,
          generations=None, generations_after=None, penalty_weight=None, seed=0, exit_rule="crossing",
          descriptor="arc"):
    """The comparison's runs for one task (a list of :class:`RunSpec`).

    ``distances``: the continuation's mutation distances (default: Table
    1's four for the task); ``penalty_weight``: w_p of the weighted runs
    (default: the task's paper weight; the weight-free runs record it but
    do not use it); ``descriptor``: the behaviour runs' descriptor kind
    (:data:`udqd.tasks.maze_task.DESCRIPTORS`; the genome runs use none)."""
    name = check_task(task)
    g, a = budget(name, quick=quick, generations=generations, generations_after=generations_after)
    w = paper_settings(name).penalty_weight if penalty_weight is None else float(penalty_weight)
    rates = DISTANCES[name] if distances is None else tuple(float(r) for r in distances)
    return [RunSpec(name, r, e, v, g, a, rate, w, seed=seed, exit_rule=exit_rule, space=sp,
                    descriptor=descriptor if sp == "behaviour" else "arc")
            for r in check_replicates(replicates) for e in exits for rate in rates for sp, v in combinations]


def _combination(df):
    space = df["space"] if "space" in df else "genome"
    return list(zip(np.broadcast_to(np.asarray(space, dtype=object), len(df)), df["variant"]))


def present(df) -> list:
    """The combinations that have rows in ``df``, in COMBINATIONS' order."""
    have = set(_combination(df)) if len(df) else set()
    return [c for c in COMBINATIONS if c in have]


def complete_blocks(df):
    """The rows of the (task, replicate, exit, distance) blocks that hold
    every combination of ``df``: a stopped run leaves some blocks part-done,
    and medians over different blocks would compare different selections."""
    if not len(df):
        return df
    combo = _combination(df)
    want = set(map(tuple, combo))
    keys = list(zip(df["task"], df["replicate"], df["exit"], df["mutation_rate"]))
    have: dict = {}
    for k, c in zip(keys, combo):
        have.setdefault(k, set()).add(tuple(c))
    keep = [want <= have[k] for k in keys]
    return df[keep].reset_index(drop=True)


def summarize(df, aggregation: str = "paper"):
    """The comparison in Table 1's layout: rows (task, metric), a column per
    combination (its title), ``paper combined`` (the paper's Table 1
    combined figure, from the paper's aggregation) and ``runs``.

    ``"paper"``: mean over the distances in ``df`` of the per-distance
    medians; ``"single"``: medians at the paper's stated distance."""
    import pandas as pd

    if aggregation not in AGGREGATIONS:
        raise ValueError(f"aggregation must be one of {AGGREGATIONS}, got {aggregation!r}")
    if not len(df):
        return pd.DataFrame()
    combos = present(df)
    df = df.assign(combination=_combination(df))
    out = []
    for task in ("planning", "control"):
        sub = df[df["task"] == task]
        if aggregation == "single":
            sub = sub[np.isclose(sub["mutation_rate"], SINGLE_DISTANCE[task])]
        if sub.empty:
            continue
        for metric in METRICS:
            row = {"task": task, "metric": metric,
                   "runs": int(sub.groupby(["combination", "mutation_rate"]).size().max())}
            for combo in combos:
                c = sub[sub["combination"] == combo]
                per_rate = [quantiles(g[metric])[0] for _, g in c.groupby("mutation_rate")]
                ok = per_rate and np.all(np.isfinite(per_rate))
                row[label(*combo)] = float(np.mean(per_rate)) if ok else np.nan
            row["paper combined"] = PAPER_TABLE1[(task, metric)]["combined"]
            out.append(row)
    if not out:  # e.g. "single" on runs at other distances only
        return pd.DataFrame()
    return pd.DataFrame(out).set_index(["task", "metric"])


def per_distance(df):
    """Median, 25 % and 75 % per task, combination, distance and metric,
    and the median of the runs' ``objective`` (the correct elites' median
    raw objective; NaN for runs from before it was recorded)."""
    import pandas as pd

    if not len(df):
        return pd.DataFrame()
    df = df.assign(combination=[label(*c) for c in _combination(df)])
    rows = []
    order = {label(*c): i for i, c in enumerate(COMBINATIONS)}
    for (task, rate, combo), g in df.groupby(["task", "mutation_rate", "combination"], sort=True):
        row = {"task": task, "mutation_rate": rate, "combination": combo, "runs": len(g),
               "seconds": float(g["seconds"].median())}
        for m in METRICS:
            row[m], row[f"{m} 25%"], row[f"{m} 75%"] = quantiles(g[m])
        # Runs from before the column have no objective.
        row["objective"] = float(g["objective"].median()) if "objective" in g and g["objective"].notna().any() \
            else np.nan
        rows.append(row)
    out = pd.DataFrame(rows)
    out["_o"] = out["combination"].map(order)
    return out.sort_values(["task", "mutation_rate", "_o"]).drop(columns="_o").reset_index(drop=True)


def by_selection_size(df):
    """How much of each combination's incorrect % the size of the user's
    selection explains: per task and combination, the runs, Pearson's r
    between the number of selected elites and incorrect %, and the median
    incorrect % of the runs whose selection is at most the task's median
    selection size (``small``) and of the others (``large``). The selection
    is the same for every combination of a (replicate, exit) block, so a
    combination that fails where the selection is small fails by the
    selection, not by its model."""
    import pandas as pd

    if not len(df):
        return pd.DataFrame()
    df = df.assign(combination=[label(*c) for c in _combination(df)])
    rows = []
    for task, t in df.groupby("task", sort=False):
        cut = float(np.median(t["selected"]))
        for combo in (label(*c) for c in COMBINATIONS):
            g = t[t["combination"] == combo]
            if len(g) < 3:
                continue
            x, y = g["selected"].to_numpy(float), g["incorrect"].to_numpy(float)
            ok = np.isfinite(x) & np.isfinite(y)
            r = float(np.corrcoef(x[ok], y[ok])[0, 1]) if ok.sum() > 2 and np.ptp(x[ok]) > 0 else np.nan
            small, large = y[ok & (x <= cut)], y[ok & (x > cut)]
            rows.append({"task": task, "combination": combo, "runs": int(ok.sum()), "r": r,
                         "median selected": cut,
                         "small": float(np.median(small)) if len(small) else np.nan,
                         "large": float(np.median(large)) if len(large) else np.nan})
    return pd.DataFrame(rows)


def targets(df) -> list[str]:
    """Issue 13's targets checked on the rows (at the single distances),
    one line each: met / not met / not measured, with the numbers."""
    single = summarize(df, "single")
    lines = []

    def cell(task, metric, combo):
        try:
            return float(single.loc[(task, metric), label(*combo)])
        except KeyError:
            return np.nan

    gb, bb = ("genome", "combined"), ("behaviour", "combined")
    gf, bf = ("genome", "combined-feasibility"), ("behaviour", "combined-feasibility")
    gg, bg = ("genome", "combined-gated"), ("behaviour", "combined-gated")
    gs, bs = ("genome", "combined-strict"), ("behaviour", "combined-strict")
    gd, bd = ("genome", "combined-drift-first"), ("behaviour", "combined-drift-first")
    gc, bc = ("genome", "combined-calibrated"), ("behaviour", "combined-calibrated")

    def control_target(combo):
        c, i, d = (cell("control", m, combo) for m in METRICS)
        name = f"Control, {label(*combo)}, 1 %"
        if not np.isfinite(c):
            return f"{name}: not measured"
        ok = c >= 75 and i <= 15 and d <= 0.05
        return (f"{name}: correct {c:.1f} % (≥ 75), incorrect {i:.1f} % (≤ 15), drift {d:.3f} (≤ 0.05): "
                f"{'met' if ok else 'not met'}")

    lines.append(control_target(bb))
    g, b = cell("planning", "correct", gb), cell("planning", "correct", bb)
    if np.isfinite(g) and np.isfinite(b):
        lines.append(f"Planning, 5 %: behaviour {b:.1f} % vs genome {g:.1f} % correct (within 3 pp or better): "
                     f"{'met' if b >= g - 3 else 'not met'}")
    else:
        lines.append("Planning, behaviour vs genome: not measured")
    def best(*combos):
        v = [x for x in (cell(task, "correct", c) for c in combos) if np.isfinite(x)]
        return max(v) if v else np.nan

    for task in ("planning", "control"):
        best_w, best_f = best(gb, bb, gg, bg), best(gf, bf, gs, bs, gd, bd, gc, bc)
        if np.isfinite(best_w) and np.isfinite(best_f):
            lines.append(f"{task.capitalize()}: best weight-free {best_f:.1f} % vs best weighted {best_w:.1f} % "
                         f"correct (within 5 pp): {'met' if best_f >= best_w - 5 else 'not met'}")
        else:
            lines.append(f"{task.capitalize()}: weight-free vs weighted not measured")
    lines += [control_target(bg), control_target(bs), control_target(bd), control_target(bc)]
    return lines
