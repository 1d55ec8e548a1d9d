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

from pathlib import Path

import numpy as np

from .._io import atomic_write_text
from . import report
from .registry import Experiment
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


# -- the report ------------------------------------------------------------


#: What the behaviour runs' descriptor is, by kind (udqd.tasks.maze_task.DESCRIPTORS).
DESCRIPTOR_TITLES = {
    "arc": "path or trajectory resampled by arc length to 32 points",
    "multiscale": "multiscale: (p(s) − p(0)) / s at 32 arc lengths s in geometric progression from 2 to 2000 "
                  "units, so which way a path left the start weighs as much as where it ended",
}


def _descriptor_md(df) -> str:
    """The descriptor kind(s) of ``df``'s behaviour runs, in words (rows
    from before the choice existed have none: the arc-length one)."""
    beh = df[df["space"] == "behaviour"] if "space" in df else df.iloc[:0]
    kinds = beh["descriptor"].fillna("arc") if "descriptor" in beh else ["arc"] * len(beh)
    return "; ".join(DESCRIPTOR_TITLES.get(k, k) for k in sorted(set(kinds)) or ["arc"])


def behaviour_markdown(table, *, title: str) -> str:
    """Table 1's layout for the comparison: task blocks, rows
    correct/incorrect/drift, a column per combination, the paper's combined
    figure last."""
    cols = [label(*c) for c in COMBINATIONS if label(*c) in table.columns]  # the ones that ran
    lines = [f"**{title}**", "", "| | " + " | ".join(cols) + " | paper, combined |", "|---" * (len(cols) + 2) + "|"]
    for task in report.TASK_ORDER:
        if task not in table.index.get_level_values(0):
            continue
        runs = int(table.loc[task]["runs"].max())
        lines.append(f"| **{report.TASK_TITLES[task]}** ({runs} runs per cell) |" + " |" * (len(cols) + 1))
        for metric in METRICS:
            if (task, metric) not in table.index:
                continue
            row = table.loc[(task, metric)]
            cells = [report.num(row[c], metric) for c in cols] + [report.paper_num(row["paper combined"], metric)]
            lines.append(f"| {report.METRIC_MD[metric]} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


#: Line styles of the combinations: colour by space, dash by rule and gate.
_SPACE_COLOUR = {"genome": "#3b4cc0", "behaviour": "#e08a00"}
_RULE_STYLE = {"weighted": ("-", "o"), "weight-free": ("--", "s"),
               "weighted + gate": ("-.", "D"), "weight-free + gate": (":", "X"),
               "drift-first": ((0, (6, 1.5, 1, 1.5, 1, 1.5)), "P"), "calibrated": ((0, (1, 1)), "*")}
BEHAVIOUR_STYLE = {f"{sp}, {r}": (ls, c) for r, (ls, _) in _RULE_STYLE.items() for sp, c in _SPACE_COLOUR.items()}
#: Median markers: one per rule (at one distance there is no line to tell
#: them apart).
BEHAVIOUR_MARKER = {f"{sp}, {r}": m for r, (_, m) in _RULE_STYLE.items() for sp in _SPACE_COLOUR}
#: Scatter markers are filled for the weighted penalty, hollow for the
#: weight-free rules.
BEHAVIOUR_FILLED = {f"{sp}, {r}": not r.startswith(("weight-free", "drift-first", "calibrated")) for r in _RULE_STYLE
                    for sp in _SPACE_COLOUR}


def behaviour_figure(per, tasks):
    """Correct % and incorrect % against the mutation distance (log axis)
    for the combinations: medians as lines, ▼/▲ the 25/75 % percentiles,
    each combination shifted a little along x so that none hides another
    (at one distance they would all sit on one vertical line)."""
    plt = report.pyplot()
    fig, axes = plt.subplots(len(tasks), 2, figsize=(10, 3.6 * len(tasks) + 1.0), squeeze=False)
    for i, task in enumerate(tasks):
        p = per[per["task"] == task]
        # The spread along x (decades): a quarter of the closest two distances.
        gaps = np.diff(np.log10(np.sort(p["mutation_rate"].unique())))
        half = min(0.08, 0.25 * gaps.min()) if len(gaps) else 0.08
        ran = [c for c in BEHAVIOUR_STYLE if c in set(p["combination"])]  # spread only those that ran
        shift = dict(zip(ran, np.linspace(-half, half, len(ran))))
        for j, m in enumerate(("correct", "incorrect")):
            ax = axes[i, j]
            for combo in ran:
                ls, c = BEHAVIOUR_STYLE[combo]
                q = p[p["combination"] == combo].sort_values("mutation_rate")
                x = q["mutation_rate"].to_numpy() * 10.0 ** shift[combo]
                ax.plot(x, q[m], linestyle=ls, marker=BEHAVIOUR_MARKER[combo], color=c, lw=2, label=combo)
                ax.scatter(x, q[f"{m} 25%"], marker="v", color=c, s=18, zorder=3)
                ax.scatter(x, q[f"{m} 75%"], marker="^", color=c, s=18, zorder=3)
            ax.set_xscale("log")
            ax.set_ylim(0, 100)
            report.distance_axes(ax, p, task, m, legend=False)
    report.figure_legend(fig, axes)
    fig.tight_layout(rect=(0, 0.7 / (3.6 * len(tasks) + 1.0), 1, 1))
    return fig


def selection_size_figure(df, tasks):
    """Per task, incorrect % of every run against the number of elites
    the user selected, one colour and marker per combination."""
    plt = report.pyplot()
    fig, axes = plt.subplots(1, len(tasks), figsize=(max(5.2 * len(tasks), 8.0), 4.8), squeeze=False)
    combo = [label(*c) for c in _combination(df)]
    df = df.assign(combination=combo)
    for ax, task in zip(axes[0], tasks):
        t = df[df["task"] == task]
        for name, (_, c) in BEHAVIOUR_STYLE.items():
            g = t[t["combination"] == name]
            if g.empty:
                continue
            ax.scatter(g["selected"], g["incorrect"], marker=BEHAVIOUR_MARKER[name], s=26, label=name,
                       facecolors=c if BEHAVIOUR_FILLED[name] else "none", edgecolors=c)
        ax.set_ylim(0, 100)
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("elites the user selected (first iteration)")
        ax.set_ylabel(report.METRIC_TITLES["incorrect"])
        ax.set_title(f"{report.TASK_TITLES[task]}: incorrect % by the size of the selection")
    report.figure_legend(fig, axes)
    fig.tight_layout(rect=(0, 0.13, 1, 1))
    return fig


def _selection_md(table) -> str:
    lines = ["| task | model, penalty | runs | r (selected, incorrect %) | incorrect %, small selections | "
             "incorrect %, large selections |", "|---|---|---|---|---|---|"]
    for _, r in table.iterrows():
        r_txt = "–" if not np.isfinite(r["r"]) else f"{r['r']:+.2f}"
        lines.append(f"| {report.TASK_TITLES[r['task']]} | {r['combination']} | {r['runs']} | {r_txt} | "
                     f"{report.num(r['small'], 'incorrect')} | {report.num(r['large'], 'incorrect')} |")
    return "\n".join(lines) + "\n"


def _behaviour_distance_md(per) -> str:
    lines = ["| task | distance | model, penalty | runs | correct % | incorrect % | drift | "
             "objective of the correct elites | s per run |",
             "|---|---|---|---|---|---|---|---|---|"]
    for _, r in per.iterrows():
        cells = [f"{report.num(r[m], m)} [{report.num(r[f'{m} 25%'], m)}, {report.num(r[f'{m} 75%'], m)}]" for m in METRICS]
        obj = f"{r['objective']:.0f}" if np.isfinite(r.get("objective", np.nan)) else "–"
        lines.append(f"| {r['task']} | {report.pct(r['mutation_rate'])} | {r['combination']} | {r['runs']} | "
                     + " | ".join(cells) + f" | {obj} | {r['seconds']:.0f} |")
    return "\n".join(lines) + "\n"


def _single_md(table, one: str) -> str:
    """The one-distance table, or why there is none."""
    if not len(table):
        return f"Not in these runs: none ran at the paper's stated distance ({one}).\n"
    return behaviour_markdown(table, title="Medians at one distance")


def write_report(df, out) -> list[Path]:
    """``behaviour.md`` (both aggregations beside the paper's combined
    figures, per-distance medians, incorrect % by the
    size of the selection), ``behaviour.png``/``.svg`` (correct/incorrect
    against the distance) and ``behaviour-selection.png``/``.svg``
    (incorrect % of every run against the size of its selection)."""
    out = Path(out)
    full = complete_blocks(df)
    partial = len(df) - len(full)
    note = (f"{partial} runs of (replicate, exit) blocks that lack a combination (a stopped run) are left out: "
            "every cell compares the same selections.\n" if partial else "")
    df = full
    tasks = report.tasks_of(df)
    per = per_distance(df)
    dists = "; ".join(f"{report.TASK_TITLES[t]} " + ", ".join(report.pct(r) for r in sorted(df[df["task"] == t]["mutation_rate"].unique()))
                      for t in tasks)
    one = "; ".join(f"{report.TASK_TITLES[t]} {report.pct(SINGLE_DISTANCE[t])}" for t in tasks)
    md = [
        "# Behaviour space and the weight-free penalty (beyond the paper)", "",
        report.settings_md(df),
        note,
        "Every run is the paper's combined variant (drift steering + seeding): the selection model fit on the "
        f"**genome** (the paper) or the **behaviour** descriptor ({_descriptor_md(df)}), with the paper's "
        "**weighted** penalty f·(1 + w_p·d) or the **weight-free** feasibility rule "
        "(d < ½ feasible; feasible beats infeasible; among feasible the shorter, among infeasible the lower "
        "drift), each without or with the **gate** (a candidate with d ≥ ½ never enters the archive, not even "
        "an empty cell; variants `combined-gated` and `combined-strict`), and the weight-free **drift-first** "
        "rule (variant `combined-drift-first`: the lower drift wins its cell, the objective only breaks ties; "
        "the weighted penalty's limit as w_p grows), and the weight-free **calibrated** rule (variant "
        "`combined-calibrated`: Deb's rule with the model's own threshold, the median drift of the selected "
        "elites each predicted as if left out of the GP fit). The last column is the paper's "
        "Table 1 combined figure (its own aggregation).", "",
        "## The paper's aggregation", "",
        f"Mean over the mutation distances in these runs ({dists}) of the per-distance medians.", "",
        behaviour_markdown(summarize(df, "paper"), title="Mean over distances of per-distance medians"),
        "## One mutation distance", "",
        f"Medians over the runs at the paper's stated distance ({one}).", "",
        _single_md(summarize(df, "single"), one),
        "## Per distance: medians [25 %, 75 %]", "",
        "The objective column: per run the median raw objective (path or trajectory length, lower is better) "
        "of the elites that take the selected exit, then the median over the runs (– for runs from before it "
        "was recorded).", "",
        _behaviour_distance_md(per),
        "![correct and incorrect against the mutation distance](behaviour.png)", "",
        "## Incorrect % by the size of the selection", "",
        "The same (replicate, exit) block gives every combination the same selection. Pearson's r between the "
        "number of elites the user selected and incorrect %, and the median incorrect % of the runs whose "
        "selection is at most the task's median size (small) and of the others (large):", "",
        _selection_md(by_selection_size(df)),
        "![incorrect % against the size of the selection](behaviour-selection.png)", "",
    ]
    written = [atomic_write_text(out / "behaviour.md", "\n".join(md))]
    written += report.save(behaviour_figure(per, tasks), out, "behaviour")
    written += report.save(selection_size_figure(df, tasks), out, "behaviour-selection")
    return written


# -- the command line -------------------------------------------------------


def _options(p) -> None:
    from ..tasks.maze_task import DESCRIPTORS
    from .options import add_penalty_weight

    add_penalty_weight(p)
    p.add_argument("--distances", nargs="+", default=["paper"], metavar="RATE",
                   help="mutation distances of the continuation: paper (Table 1's four per task, the "
                   "default), single (the one the paper's text states: 1 %% control, 5 %% planning) or "
                   "fractions of the gene range (0.01 = 1 %%)")
    p.add_argument("--descriptor", choices=list(DESCRIPTORS), default="arc",
                   help="the behaviour model's descriptor: arc (the path at 32 equal steps of arc length, the "
                   "default) or multiscale (where the path has led after 32 geometric arc lengths, 2 to 2000 "
                   "units; part of each behaviour run's settings)")
    p.add_argument("--variants", nargs="+", choices=VARIANTS, default=None, metavar="VARIANT",
                   help="which combined variants to compare (default: all of " + ", ".join(VARIANTS) + ")")
    p.add_argument("--spaces", nargs="+", choices=["genome", "behaviour"], default=None, metavar="SPACE",
                   help="which model spaces: genome, behaviour (default: both)")


def rates(distances):
    """``--distances``: "paper", "single", or mutation distances as
    fractions of the gene range (a tuple)."""
    if isinstance(distances, str):
        return distances
    if distances in (["paper"], ["single"]):
        return distances[0]
    try:
        out = tuple(float(d) for d in distances)
    except ValueError:
        raise ValueError(f"--distances takes paper, single or fractions of the gene range, got {distances}") from None
    if any(not (0 < r < 1) for r in out):
        raise ValueError(f"--distances must be fractions of the gene range in (0, 1), got {list(out)}")
    return out


def _specs_of(args, task: str) -> list:
    from .options import common, penalty_weight

    c = common(args)
    extra = penalty_weight(args)
    r = rates(getattr(args, "distances", "paper"))
    if r == "single":
        extra["distances"] = (SINGLE_DISTANCE[task],)
    elif r != "paper":
        extra["distances"] = r
    if getattr(args, "descriptor", "arc") != "arc":
        extra["descriptor"] = args.descriptor
    if getattr(args, "variants", None) or getattr(args, "spaces", None):
        extra["combinations"] = choose(args.variants, args.spaces)
    return specs(task, c.pop("replicates"), **c, **extra)


EXPERIMENT = Experiment(
    "behaviour", "beyond the paper: genome vs behaviour model x weighted vs weight-free penalty, without and "
    "with the gate, and the weight-free drift-first and calibrated rules (combined), 4 mutation distances x "
    "6 replicates x 3 exits", specs=_specs_of, write=write_report, options=_options, headline=True)
