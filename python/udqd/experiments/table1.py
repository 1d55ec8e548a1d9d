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

from pathlib import Path

import numpy as np

from .._io import atomic_write_text
from ..variants import PAPER_VARIANTS as VARIANTS
from . import report
from .registry import Experiment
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


# -- the report ------------------------------------------------------------


def table1_markdown(table, *, title: str) -> str:
    """A Table-1 layout: task blocks, rows correct/incorrect/drift, columns
    the variants, cells ``ours (paper)``; drift of ``none`` is ``–`` as in
    the paper."""
    lines = [f"**{title}**", "", "| | " + " | ".join(report.VARIANT_TITLES[v] for v in VARIANTS) + " |",
             "|---" * (len(VARIANTS) + 1) + "|"]
    for task in report.TASK_ORDER:
        if task not in table.index.get_level_values(0):
            continue
        runs = int(table.loc[task]["runs"].max())
        lines.append(f"| **{report.TASK_TITLES[task]}** ({runs} runs per cell) |" + " |" * len(VARIANTS))
        for metric in METRICS:
            if (task, metric) not in table.index:
                continue
            row = table.loc[(task, metric)]
            cells = []
            for v in VARIANTS:
                ours = None if (metric == "drift" and v == "none") else row[v]
                cells.append(f"{report.num(ours, metric)} ({report.paper_num(row[f'{v} (paper)'], metric)})")
            lines.append(f"| {report.METRIC_MD[metric]} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def target_check(table, *, tolerance=10.0) -> str:
    """Which cells are within ``tolerance`` percentage points of the paper
    (drift: within 0.1), and whether combined has the lowest incorrect %."""
    out = []
    for (task, metric), row in table.iterrows():
        for v in VARIANTS:
            paper = row[f"{v} (paper)"]
            if paper is None or not np.isfinite(paper) or (metric == "drift" and v == "none") or not np.isfinite(row[v]):
                continue
            tol = 0.1 if metric == "drift" else tolerance
            off = row[v] - paper
            if abs(off) > tol:
                out.append(f"- {report.TASK_TITLES[task]}, {report.METRIC_MD[metric]}, {report.VARIANT_TITLES[v]}: "
                           f"{report.num(row[v], metric)} vs {report.paper_num(paper, metric)} (off by {off:+.3g})")
        if metric == "incorrect":
            c = row["combined"]
            worse = [report.VARIANT_TITLES[v] for v in ("udhm", "seeding") if np.isfinite(row[v]) and c > row[v]]
            if worse:
                out.append(f"- {report.TASK_TITLES[task]}: combined's incorrect % ({c:.1f}) is above "
                           + ", ".join(worse))
    if not out:
        if not any(np.isfinite(v) for v in table.filter(like="(paper)").to_numpy(dtype=float).ravel()):
            return "Combined has the lowest incorrect % (the paper has no figures for this task).\n"
        return f"Every cell is within {tolerance:g} pp (drift 0.1) of the paper; combined has the lowest incorrect %.\n"
    return f"Cells more than {tolerance:g} pp (drift: 0.1) from the paper, and ordering misses:\n\n" + "\n".join(out) + "\n"


def write_report(df, out) -> list[Path]:
    """``table1.md`` with both aggregations beside the paper, the
    per-distance medians and percentiles, and ``table1.png``/``.svg``."""
    out = Path(out)
    tasks = report.tasks_of(df)
    paper = summarize(df, "paper")
    single = summarize(df, "single")
    per = per_distance(df)
    dist = "; ".join(f"{report.TASK_TITLES[t]} " + ", ".join(report.pct(r) for r in DISTANCES[t]) for t in tasks)
    one = "; ".join(f"{report.TASK_TITLES[t]} {report.pct(SINGLE_DISTANCE[t])}" for t in tasks)
    # The paper's aggregation needs the four distances; a --distances single run has one.
    complete = all(set(DISTANCES[t]) <= set(df.loc[df["task"] == t, "mutation_rate"]) for t in tasks)
    md = ["# Table 1: user selection drift (ours, paper in brackets)", "", report.settings_md(df)]
    if complete:
        md += [
            "## The paper's aggregation (headline)", "",
            f"Each cell is the mean over the mutation distances ({dist}) of the medians over the runs at each "
            "distance — how the authors' `fillmytable.m` computed the paper's Table 1.", "",
            table1_markdown(paper, title="Mean over distances of per-distance medians"),
            target_check(paper),
        ]
    else:
        md += [f"Only part of the paper's mutation distances ({dist}) were run, so the paper's aggregation "
               "(the mean of the per-distance medians) is not given; the paper's numbers are beside the "
               "one-distance medians below.", ""]
    md += [
        "## One mutation distance", "",
        f"Medians over the runs at the distance the paper's text states ({one}).", "",
        table1_markdown(single, title="Medians at one distance"),
        "## Per distance: medians [25 %, 75 %]", "",
        report.distance_markdown(per, ["none", "udhm", "seeding", "combined"]),
        report.first_goal_md(df, ("task", "mutation_rate", "variant")),
        "![Table 1 per distance](table1.png)", "",
    ]
    written = [atomic_write_text(out / "table1.md", "\n".join(md))]
    fig = report.distance_figure(per, None, None, tasks, variants=("none", "udhm", "seeding", "combined"))
    written += report.save(fig, out, "table1")
    return written




# -- the command line -------------------------------------------------------


def _options(p) -> None:
    from .options import add_penalty_weight

    add_penalty_weight(p)
    p.add_argument("--distances", choices=["paper", "single"], default="paper",
                   help="paper: the four mutation distances Table 1 averages over; single: only the one "
                   "the paper's text states (1 %% control, 5 %% planning), a quarter of the runs")


def _specs_of(args, task: str) -> list:
    from .options import common, penalty_weight

    c = common(args)
    extra = penalty_weight(args)
    if getattr(args, "distances", "paper") == "single":
        extra["distances"] = (SINGLE_DISTANCE[task],)
    return specs(task, c.pop("replicates"), **c, **extra)


EXPERIMENT = Experiment(
    "table1", "the paper's Table 1: 4 mutation distances x 6 replicates x 3 exits x 4 variants",
    specs=_specs_of, write=write_report, options=_options, headline=True)
