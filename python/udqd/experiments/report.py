"""Markdown reports and figures of the three experiments, laid out like the
paper's Table 1, Fig. 8 and Fig. 9 (matplotlib, PNG + SVG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._io import atomic_savefig, atomic_write_text
from .stats import METRICS, quantiles

TASK_TITLES = {"planning": "Path planning", "control": "Control", "airfoil": "Airfoil"}
#: The order tasks appear in the reports.
TASK_ORDER = tuple(TASK_TITLES)
VARIANT_TITLES = {"none": "none", "udhm": "UDHM", "seeding": "Seeding", "combined": "Combined"}
METRIC_TITLES = {"correct": "correct %", "incorrect": "incorrect %", "drift": "drift $d_M$"}
METRIC_MD = {"correct": "correct %", "incorrect": "incorrect %", "drift": "drift"}
#: Fig. 9's line styles (the authors' ``mutationRateComparisons.m``) and colours.
STYLE = {"udhm": ("--", "#3b4cc0"), "seeding": (":", "#1fa187"), "combined": ("-", "#e08a00")}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _num(v, metric) -> str:
    if v is None or not np.isfinite(v):
        return "–"
    return f"{v:.3f}" if metric == "drift" else f"{v:.1f}"


def _paper(v, metric) -> str:
    if v is None or not np.isfinite(v):
        return "–"
    return f"{v:.2f}" if metric == "drift" else f"{v:g}"


def pct(rate: float) -> str:
    """A mutation distance as the paper writes it (0.0001 → ``0.01 %``)."""
    return f"{100 * rate:.4g} %"


def table1_markdown(table, *, title: str) -> str:
    """A Table-1 layout: task blocks, rows correct/incorrect/drift, columns
    the variants, cells ``ours (paper)``; drift of ``none`` is ``–`` as in
    the paper."""
    from ..udhm import VARIANTS

    lines = [f"**{title}**", "", "| | " + " | ".join(VARIANT_TITLES[v] for v in VARIANTS) + " |",
             "|---" * (len(VARIANTS) + 1) + "|"]
    for task in TASK_ORDER:
        if task not in table.index.get_level_values(0):
            continue
        runs = int(table.loc[task]["runs"].max())
        lines.append(f"| **{TASK_TITLES[task]}** ({runs} runs per cell) |" + " |" * len(VARIANTS))
        for metric in METRICS:
            if (task, metric) not in table.index:
                continue
            row = table.loc[(task, metric)]
            cells = []
            for v in VARIANTS:
                ours = None if (metric == "drift" and v == "none") else row[v]
                cells.append(f"{_num(ours, metric)} ({_paper(row[f'{v} (paper)'], metric)})")
            lines.append(f"| {METRIC_MD[metric]} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def target_check(table, *, tolerance=10.0) -> str:
    """Which cells are within ``tolerance`` percentage points of the paper
    (drift: within 0.1), and whether combined has the lowest incorrect %."""
    from ..udhm import VARIANTS

    out = []
    for (task, metric), row in table.iterrows():
        for v in VARIANTS:
            paper = row[f"{v} (paper)"]
            if paper is None or not np.isfinite(paper) or (metric == "drift" and v == "none") or not np.isfinite(row[v]):
                continue
            tol = 0.1 if metric == "drift" else tolerance
            off = row[v] - paper
            if abs(off) > tol:
                out.append(f"- {TASK_TITLES[task]}, {METRIC_MD[metric]}, {VARIANT_TITLES[v]}: "
                           f"{_num(row[v], metric)} vs {_paper(paper, metric)} (off by {off:+.3g})")
        if metric == "incorrect":
            c = row["combined"]
            worse = [VARIANT_TITLES[v] for v in ("udhm", "seeding") if np.isfinite(row[v]) and c > row[v]]
            if worse:
                out.append(f"- {TASK_TITLES[task]}: combined's incorrect % ({c:.1f}) is above "
                           + ", ".join(worse))
    if not out:
        if not any(np.isfinite(v) for v in table.filter(like="(paper)").to_numpy(dtype=float).ravel()):
            return "Combined has the lowest incorrect % (the paper has no figures for this task).\n"
        return f"Every cell is within {tolerance:g} pp (drift 0.1) of the paper; combined has the lowest incorrect %.\n"
    return f"Cells more than {tolerance:g} pp (drift: 0.1) from the paper, and ordering misses:\n\n" + "\n".join(out) + "\n"


def distance_markdown(per, variants) -> str:
    """Per-distance medians with [25 %, 75 %] percentiles."""
    lines = ["| task | distance | variant | runs | correct % | incorrect % | drift |", "|---|---|---|---|---|---|---|"]
    for _, r in per[per["variant"].isin(variants)].iterrows():
        cells = [f"{_num(r[m], m)} [{_num(r[f'{m} 25%'], m)}, {_num(r[f'{m} 75%'], m)}]" for m in METRICS]
        lines.append(f"| {r['task']} | {pct(r['mutation_rate'])} | {VARIANT_TITLES[r['variant']]} | {r['runs']} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def ks_markdown(ks) -> str:
    lines = ["| task | distance | correct: D, p | incorrect: D, p | drift: D, p |", "|---|---|---|---|---|"]
    for _, r in ks.iterrows():
        cells = [f"{r[f'{m} D']:.2f}, {r[f'{m} p']:.3g} {r[f'{m} sig']}".rstrip() for m in METRICS]
        lines.append(f"| {r['task']} | {pct(r['mutation_rate'])} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _save(fig, out: Path, stem: str) -> list[Path]:
    plt = _plt()
    paths = [atomic_savefig(fig, out / f"{stem}.png", dpi=110, bbox_inches="tight"),
             atomic_savefig(fig, out / f"{stem}.svg", bbox_inches="tight")]
    plt.close(fig)
    return paths


def mutation_figure(per, base, ks, tasks, *, variants=("udhm", "seeding", "combined")):
    """Fig. 9: per task a row of three panels (correct %, incorrect %,
    drift) against the mutation distance (log axes as the paper's); lines
    are medians, ▼/▲ the 25/75 % percentiles, the grey dotted line the
    no-selection baseline, asterisks the KS test combined vs seeding."""
    plt = _plt()
    fig, axes = plt.subplots(len(tasks), 3, figsize=(13, 3.6 * len(tasks)), squeeze=False)
    for i, task in enumerate(tasks):
        p = per[per["task"] == task]
        for j, m in enumerate(METRICS):
            ax = axes[i, j]
            for v in variants:
                q = p[p["variant"] == v].sort_values("mutation_rate")
                if q.empty:
                    continue
                ls, c = STYLE.get(v, ("-.", "grey"))
                x = q["mutation_rate"].to_numpy()
                # a marker on each median: a single distance draws no line
                ax.plot(x, q[m], ls, color=c, lw=2.5, marker="o", ms=5, label=VARIANT_TITLES[v])
                ax.scatter(x, q[f"{m} 25%"], marker="v", color=c, s=28, zorder=3)
                ax.scatter(x, q[f"{m} 75%"], marker="^", color=c, s=28, zorder=3)
            b = base[base["task"] == task] if base is not None else None
            if b is not None and len(b) and m != "drift":
                ax.axhline(float(b[m].iloc[0]), ls=":", color="grey", lw=1.5, label="no selection")
            ax.set_xscale("log")
            if m == "drift":
                ax.set_yscale("log")
            else:
                ax.set_ylim(0, 100)
            if ks is not None and len(ks):
                k = ks[ks["task"] == task]
                top = ax.get_ylim()[1]
                for _, r in k.iterrows():
                    if r[f"{m} sig"]:
                        ax.annotate(r[f"{m} sig"], (r["mutation_rate"], top), ha="center", va="top",
                                    fontsize=13, annotation_clip=False)
            _distance_axes(ax, p, task, m, legend=j == 0)
    fig.tight_layout()
    return fig


def _distance_axes(ax, p, task, m, legend):
    """Ticks at the measured mutation distances, grid, labels and title of
    one metric-against-distance panel (the sweep and the behaviour figure)."""
    rates = sorted(p["mutation_rate"].unique())
    ax.set_xticks(rates)
    ax.set_xticklabels([f"{100 * r:.3g}" for r in rates], rotation=45, fontsize=7)
    ax.minorticks_off()
    ax.grid(True, alpha=0.3)
    ax.set_xlabel("mutation distance (% of gene range)")
    ax.set_ylabel(METRIC_TITLES[m])
    ax.set_title(f"{TASK_TITLES[task]}: {METRIC_MD[m]}")
    if legend:
        ax.legend(fontsize=8, loc="best")


def penalty_figure(ch, tasks):
    """Fig. 8: per task, Δ correct (pp), Δ incorrect (pp) and drift
    against w_p > 0 (log axis): every run as a dot, the median dotted, the
    mean solid."""
    plt = _plt()
    panels = [("d_correct", "Δ correct vs w_p = 0 (pp)"), ("d_incorrect", "Δ incorrect vs w_p = 0 (pp)"),
              ("drift", "user selection drift")]
    fig, axes = plt.subplots(len(tasks), 3, figsize=(13, 3.6 * len(tasks)), squeeze=False)
    for i, task in enumerate(tasks):
        c = ch[(ch["task"] == task) & (ch["penalty_weight"] > 0)]
        for j, (col, label) in enumerate(panels):
            ax = axes[i, j]
            ax.scatter(c["penalty_weight"], c[col], s=14, alpha=0.7, label="runs")
            g = c.groupby("penalty_weight")[col]
            w = np.array(sorted(c["penalty_weight"].unique()))
            ax.plot(w, [quantiles(g.get_group(x))[0] for x in w], "k:", lw=2, label="median")
            ax.plot(w, g.mean().reindex(w), "k-", lw=1.5, label="mean")
            ax.set_xscale("log")
            ax.grid(True, alpha=0.3)
            ax.set_xlabel("penalty weight w_p")
            ax.set_ylabel(label)
            ax.set_title(TASK_TITLES[task])
            if j == 0:
                ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def _settings_md(df) -> str:
    parts = []
    for task, g in df.groupby("task"):
        # Rows record `children` only where it is not the paper's (RunSpec).
        kids = sorted(int(c) for c in g["children"].dropna().unique()) if "children" in g else []
        kids = f" × {kids[0] if len(kids) == 1 else kids} children" if kids else ""
        parts.append(f"- {TASK_TITLES[task]}: {g['replicate'].nunique()} replicates, exits "
                     f"{sorted(g['exit'].unique().tolist())}, first iteration {int(g['generations'].iloc[0])} "
                     f"generations{kids}, continuation {int(g['generations_after'].iloc[0])}, "
                     f"w_p {sorted(g['penalty_weight'].unique().tolist())}, exit rule {g['exit_rule'].iloc[0]}, "
                     f"udqd {g['version'].iloc[0]}; {len(g)} runs, {g['seconds'].sum():.0f} s of run time "
                     f"({g['seconds'].mean():.1f} s per run)")
    parts.append(_blas_md(df))
    return "\n".join(parts) + "\n"


def _blas_md(df) -> str:
    """The BLAS kernels the rows' models were computed with, and a warning
    when there is more than one set (docs/design.md §6, "Across machines")."""
    from .blas import of_rows

    found = of_rows(df)
    line = "- BLAS kernels of the selection model: " + " and ".join(f"`{k}`" for k in found)
    if len(found) > 1:
        line += (f"\n- **These runs mix {len(found)} sets of BLAS kernels** (or rows that did not record "
                 "theirs): the model's numbers, and the runs its penalty steers, can differ between kernels. "
                 "To compare with one set, rerun on one kind of machine or with the same `OPENBLAS_CORETYPE`.")
    return line


def _first_goal_md(df, group) -> str:
    if "correct_first_goal" not in df or df["correct_first_goal"].isna().all():
        return ""
    lines = ["", "### With the authors' exit rule (second metric)", "",
             "Medians of correct / incorrect % when an elite's exit is the first ring-1 exit centre its "
             "path comes within 30 units of after its last point inside ring 1 (`evalFirstGoal.m`).", "",
             "| " + " | ".join(group) + " | correct % | incorrect % |", "|---" * (len(group) + 2) + "|"]
    for key, g in df.groupby(list(group), sort=True):
        key = key if isinstance(key, tuple) else (key,)
        lines.append("| " + " | ".join(pct(k) if col == "mutation_rate" else f"{k:g}" if isinstance(k, float) else str(k)
                                   for col, k in zip(group, key))
                     + f" | {_num(quantiles(g['correct_first_goal'])[0], 'correct')} | "
                     f"{_num(quantiles(g['incorrect_first_goal'])[0], 'incorrect')} |")
    return "\n".join(lines) + "\n"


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


def write_table1(df, out) -> list[Path]:
    """``table1.md`` with both aggregations beside the paper, the
    per-distance medians and percentiles, and ``table1.png``/``.svg``."""
    from .table1 import DISTANCES, SINGLE_DISTANCE, per_distance, summarize

    out = Path(out)
    tasks = [t for t in TASK_ORDER if t in set(df["task"])]
    paper = summarize(df, "paper")
    single = summarize(df, "single")
    per = per_distance(df)
    dist = "; ".join(f"{TASK_TITLES[t]} " + ", ".join(pct(r) for r in DISTANCES[t]) for t in tasks)
    one = "; ".join(f"{TASK_TITLES[t]} {pct(SINGLE_DISTANCE[t])}" for t in tasks)
    # The paper's aggregation needs the four distances; a --distances single run has one.
    complete = all(set(DISTANCES[t]) <= set(df.loc[df["task"] == t, "mutation_rate"]) for t in tasks)
    md = ["# Table 1: user selection drift (ours, paper in brackets)", "", _settings_md(df)]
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
        distance_markdown(per, ["none", "udhm", "seeding", "combined"]),
        _first_goal_md(df, ("task", "mutation_rate", "variant")),
        "![Table 1 per distance](table1.png)", "",
    ]
    written = [atomic_write_text(out / "table1.md", "\n".join(md))]
    fig = mutation_figure(per, None, None, tasks, variants=("none", "udhm", "seeding", "combined"))
    written += _save(fig, out, "table1")
    return written


def write_mutation_sweep(df, out) -> list[Path]:
    """``mutation_sweep.md`` and ``mutation_sweep.png``/``.svg`` (Fig. 9)."""
    from .mutation_sweep import summarize

    out = Path(out)
    tasks = [t for t in TASK_ORDER if t in set(df["task"])]
    per, base, ks = summarize(df)
    md = [
        "# Mutation-distance sweep (paper Fig. 9)", "",
        _settings_md(df),
        "Medians over the runs with [25 %, 75 %] percentiles. The no-selection baseline (variant none at the "
        "task's paper mutation rate) is the grey dotted line in the figure.", "",
        distance_markdown(per, ["udhm", "seeding", "combined"]),
        "Baseline (no selection):", "",
        distance_markdown(base, ["none"]),
        "## Two-sample Kolmogorov–Smirnov test, combined vs seeding", "",
        "`scipy.stats.ks_2samp` over the runs at each distance; * p < 0.05, ** p < 0.005.", "",
        ks_markdown(ks),
        _first_goal_md(df, ("task", "mutation_rate", "variant")),
        "![Fig. 9](mutation_sweep.png)", "",
    ]
    written = [atomic_write_text(out / "mutation_sweep.md", "\n".join(md))]
    written += _save(mutation_figure(per, base, ks, tasks), out, "mutation_sweep")
    return written


def write_penalty_sweep(df, out) -> list[Path]:
    """``penalty_sweep.md`` and ``penalty_sweep.png``/``.svg`` (Fig. 8)."""
    from .penalty_sweep import changes, summarize

    out = Path(out)
    tasks = [t for t in TASK_ORDER if t in set(df["task"])]
    s = summarize(df)
    lines = ["| task | w_p | runs | Δ correct (pp) | Δ incorrect (pp) | drift |", "|---|---|---|---|---|---|"]
    for _, r in s.iterrows():
        cells = [f"{r[m]:.1f} [{r[f'{m} 25%']:.1f}, {r[f'{m} 75%']:.1f}]" for m in ("d_correct", "d_incorrect")]
        cells.append(f"{_num(r['drift'], 'drift')} [{_num(r['drift 25%'], 'drift')}, {_num(r['drift 75%'], 'drift')}]")
        lines.append(f"| {r['task']} | {r['penalty_weight']:g} | {r['runs']} | " + " | ".join(cells) + " |")
    md = [
        "# Penalty-weight sweep (paper Fig. 8)", "",
        _settings_md(df),
        "UDHM runs at mutation distance 5 %; changes against the w_p = 0 run of the same replicate "
        "(percentage points); medians [25 %, 75 %]. The paper chose w_p = 10 (planning) and 200 (control).", "",
        "\n".join(lines) + "\n",
        _first_goal_md(df, ("task", "penalty_weight")),
        "![Fig. 8](penalty_sweep.png)", "",
    ]
    written = [atomic_write_text(out / "penalty_sweep.md", "\n".join(md))]
    written += _save(penalty_figure(changes(df), tasks), out, "penalty_sweep")
    return written


# -- beyond the paper: behaviour space x weight-free ------------------------------


def behaviour_markdown(table, *, title: str) -> str:
    """Table 1's layout for the comparison: task blocks, rows
    correct/incorrect/drift, a column per combination, the paper's combined
    figure last."""
    from .behaviour import COMBINATIONS, label

    cols = [label(*c) for c in COMBINATIONS if label(*c) in table.columns]  # the ones that ran
    lines = [f"**{title}**", "", "| | " + " | ".join(cols) + " | paper, combined |", "|---" * (len(cols) + 2) + "|"]
    for task in TASK_ORDER:
        if task not in table.index.get_level_values(0):
            continue
        runs = int(table.loc[task]["runs"].max())
        lines.append(f"| **{TASK_TITLES[task]}** ({runs} runs per cell) |" + " |" * (len(cols) + 1))
        for metric in METRICS:
            if (task, metric) not in table.index:
                continue
            row = table.loc[(task, metric)]
            cells = [_num(row[c], metric) for c in cols] + [_paper(row["paper combined"], metric)]
            lines.append(f"| {METRIC_MD[metric]} | " + " | ".join(cells) + " |")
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
    plt = _plt()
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
            _distance_axes(ax, p, task, m, legend=False)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.7 / (3.6 * len(tasks) + 1.0), 1, 1))
    return fig


def selection_figure(df, tasks):
    """Per task, incorrect % of every run against the number of elites
    the user selected, one colour and marker per combination."""
    from .behaviour import _combination, label

    plt = _plt()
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
        ax.set_ylabel(METRIC_TITLES["incorrect"])
        ax.set_title(f"{TASK_TITLES[task]}: incorrect % by the size of the selection")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.13, 1, 1))
    return fig


def _selection_md(table) -> str:
    lines = ["| task | model, penalty | runs | r (selected, incorrect %) | incorrect %, small selections | "
             "incorrect %, large selections |", "|---|---|---|---|---|---|"]
    for _, r in table.iterrows():
        r_txt = "–" if not np.isfinite(r["r"]) else f"{r['r']:+.2f}"
        lines.append(f"| {TASK_TITLES[r['task']]} | {r['combination']} | {r['runs']} | {r_txt} | "
                     f"{_num(r['small'], 'incorrect')} | {_num(r['large'], 'incorrect')} |")
    return "\n".join(lines) + "\n"


def _behaviour_distance_md(per) -> str:
    lines = ["| task | distance | model, penalty | runs | correct % | incorrect % | drift | "
             "objective of the correct elites | s per run |",
             "|---|---|---|---|---|---|---|---|---|"]
    for _, r in per.iterrows():
        cells = [f"{_num(r[m], m)} [{_num(r[f'{m} 25%'], m)}, {_num(r[f'{m} 75%'], m)}]" for m in METRICS]
        obj = f"{r['objective']:.0f}" if np.isfinite(r.get("objective", np.nan)) else "–"
        lines.append(f"| {r['task']} | {pct(r['mutation_rate'])} | {r['combination']} | {r['runs']} | "
                     + " | ".join(cells) + f" | {obj} | {r['seconds']:.0f} |")
    return "\n".join(lines) + "\n"


def _single_md(table, one: str) -> str:
    """The one-distance table, or why there is none."""
    if not len(table):
        return f"Not in these runs: none ran at the paper's stated distance ({one}).\n"
    return behaviour_markdown(table, title="Medians at one distance")


def write_behaviour(df, out) -> list[Path]:
    """``behaviour.md`` (both aggregations beside the paper's combined
    figures, per-distance medians, the issue's targets, incorrect % by the
    size of the selection), ``behaviour.png``/``.svg`` (correct/incorrect
    against the distance) and ``behaviour-selection.png``/``.svg``
    (incorrect % of every run against the size of its selection)."""
    from .behaviour import by_selection_size, complete_blocks, per_distance, summarize, targets
    from .table1 import SINGLE_DISTANCE

    out = Path(out)
    full = complete_blocks(df)
    partial = len(df) - len(full)
    note = (f"{partial} runs of (replicate, exit) blocks that lack a combination (a stopped run) are left out: "
            "every cell compares the same selections.\n" if partial else "")
    df = full
    tasks = [t for t in TASK_ORDER if t in set(df["task"])]
    per = per_distance(df)
    dists = "; ".join(f"{TASK_TITLES[t]} " + ", ".join(pct(r) for r in sorted(df[df["task"] == t]["mutation_rate"].unique()))
                      for t in tasks)
    one = "; ".join(f"{TASK_TITLES[t]} {pct(SINGLE_DISTANCE[t])}" for t in tasks)
    md = [
        "# Behaviour space and the weight-free penalty (beyond the paper)", "",
        _settings_md(df),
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
        "## Targets (issue 13, at one distance)", "",
        "\n".join(f"- {t}" for t in targets(df)) + "\n",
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
    written += _save(behaviour_figure(per, tasks), out, "behaviour")
    written += _save(selection_figure(df, tasks), out, "behaviour-selection")
    return written
