"""Table 1 of the paper (docs/design.md §7): per task, 6 replicates × 3
selected exits, each continued with the four variants (none, UDHM, seeding,
combined), at each of the paper's four mutation distances of the
continuation; correct %, incorrect % and drift on the final archive.

Two aggregations, both reported:

* **paper** — what the authors' ``fillmytable.m`` computed: per mutation
  distance the median over the 18 runs, then the mean of those medians over
  the four distances (control 0.001 %, 0.01 %, 0.1 %, 1 %; planning 1.5 %,
  2 %, 5 %, 8 % of the gene range). The headline table.
* **single** — medians over the 18 runs at the one distance the paper's text
  states (1 % control, 5 % planning).

Per replicate the first MAP-Elites iteration is run once; per exit the model
is fit once and shared by every variant and distance (see
:mod:`udqd.experiments.runner`).
"""

from __future__ import annotations

import numpy as np

from ..udhm import VARIANTS
from .runs import RunSpec, budget, check_replicates, check_task, paper_settings
from .stats import METRICS, quantiles

#: The paper's Table 1, for comparison.
PAPER_TABLE1 = {
    ("planning", "correct"): {"none": 33, "udhm": 58, "seeding": 65, "combined": 72},
    ("planning", "incorrect"): {"none": 66, "udhm": 39, "seeding": 18, "combined": 7},
    ("planning", "drift"): {"none": None, "udhm": 0.01, "seeding": 0.17, "combined": 0.00},
    ("control", "correct"): {"none": 33, "udhm": 60, "seeding": 44, "combined": 60},
    ("control", "incorrect"): {"none": 66, "udhm": 39, "seeding": 52, "combined": 36},
    ("control", "drift"): {"none": None, "udhm": 0.03, "seeding": 0.48, "combined": 0.02},
}

#: The four mutation distances (σ / gene range) Table 1 averages over; the
#: airfoil task (not in the paper) runs at its own one (its settings').
DISTANCES = {"planning": (0.015, 0.02, 0.05, 0.08), "control": (1e-5, 1e-4, 1e-3, 1e-2), "airfoil": (0.05,)}
#: The distance the paper's text states (the single-distance table).
SINGLE_DISTANCE = {"planning": 0.05, "control": 0.01, "airfoil": 0.05}
AGGREGATIONS = ("paper", "single")


def specs(task: str, replicates=6, *, exits=None, variants=VARIANTS, distances=None, quick=False,
          generations=None, generations_after=None, penalty_weight=None, seed=0, exit_rule="crossing"):
    """The runs of Table 1 for one task (a list of :class:`RunSpec`);
    ``exits``: the selections (default: the task's, the maze tasks' three
    exits, the airfoil task's nose-radius rule)."""
    from .selections import exits as task_exits

    name = check_task(task)
    exits = task_exits(name) if exits is None else tuple(exits)
    g, a = budget(name, quick=quick, generations=generations, generations_after=generations_after)
    w = paper_settings(name).penalty_weight if penalty_weight is None else float(penalty_weight)
    rates = DISTANCES[name] if distances is None else tuple(distances)
    return [RunSpec(name, r, e, v, g, a, rate, w, seed=seed, exit_rule=exit_rule)
            for r in check_replicates(replicates) for e in exits for rate in rates for v in variants]


def summarize(df, aggregation: str = "paper"):
    """Table 1 from run rows: rows (task, metric), columns ``<variant>``,
    ``<variant> (paper)`` and ``runs`` (runs per variant and distance).

    ``aggregation="paper"``: mean over the distances in ``df`` of the
    per-distance medians; ``"single"``: medians at the paper's stated
    distance (1 % control, 5 % planning)."""
    import pandas as pd

    if aggregation not in AGGREGATIONS:
        raise ValueError(f"aggregation must be one of {AGGREGATIONS}, got {aggregation!r}")
    out = []
    keys = list(PAPER_TABLE1) + [(t, m) for t in sorted(set(df["task"]) - {t for t, _ in PAPER_TABLE1})
                                 for m in ("correct", "incorrect", "drift")]
    for task, metric in keys:
        paper = PAPER_TABLE1.get((task, metric), dict.fromkeys(VARIANTS))
        sub = df[df["task"] == task]
        if aggregation == "single":
            sub = sub[np.isclose(sub["mutation_rate"], SINGLE_DISTANCE[task])]
        if sub.empty:
            continue
        row = {"task": task, "metric": metric,
               "runs": int(sub.groupby(["variant", "mutation_rate"]).size().max())}
        for v in VARIANTS:
            per_rate = [quantiles(g[metric])[0] for _, g in sub[sub["variant"] == v].groupby("mutation_rate")]
            row[v] = float(np.mean(per_rate)) if per_rate and np.all(np.isfinite(per_rate)) else np.nan
            row[f"{v} (paper)"] = paper[v]
        out.append(row)
    return pd.DataFrame(out).set_index(["task", "metric"])


def per_distance(df):
    """Median, 25 % and 75 % per task, variant, distance and metric (the
    numbers behind both aggregations)."""
    import pandas as pd

    rows = []
    for (task, v, rate), g in df.groupby(["task", "variant", "mutation_rate"], sort=True):
        row = {"task": task, "variant": v, "mutation_rate": rate, "runs": len(g)}
        for m in METRICS:
            row[m], row[f"{m} 25%"], row[f"{m} 75%"] = quantiles(g[m])
        rows.append(row)
    out = pd.DataFrame(rows)
    if len(out):  # the paper's variant order, not alphabetical
        order = {v: i for i, v in enumerate(VARIANTS)}
        out = out.sort_values(["task", "mutation_rate", "variant"], key=lambda c: c.map(order) if c.name == "variant" else c)
    return out.reset_index(drop=True)


def run_table1(task: str = "planning", *, out, replicates=6, client=None, progress=True, **settings):
    """Run Table 1's missing runs for ``task`` into the store at ``out``
    (a folder) and return the rows of exactly these settings. ``client``: a
    Dask client (default: a LocalCluster from
    :func:`~udqd.experiments.runner.connect`)."""
    from .runner import close, connect, run_specs
    from .store import RunStore

    todo = specs(task, replicates, **settings)
    store = RunStore(out)
    with store:
        if set(s.key for s in todo) - store.done_keys():
            own = client is None
            client = connect(quiet=not progress) if own else client
            try:
                run_specs(todo, store, client, progress=progress, desc=f"Table 1 ({task})")
            finally:
                if own:
                    close(client)
        return store.rows([s.key for s in todo])
