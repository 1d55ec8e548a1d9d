"""What the experiments' reports share: titles, number formats, the
protocol paragraph, the per-distance table and figure, saving figures
(matplotlib, PNG + SVG). Each experiment's own report is written by its
module (:mod:`udqd.experiments.registry`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._io import atomic_savefig
from .stats import METRICS, quantiles

TASK_TITLES = {"planning": "Path planning", "control": "Control", "airfoil": "Airfoil"}
#: The order tasks appear in the reports.
TASK_ORDER = tuple(TASK_TITLES)
VARIANT_TITLES = {"none": "none", "udhm": "UDHM", "seeding": "Seeding", "combined": "Combined"}
METRIC_TITLES = {"correct": "correct %", "incorrect": "incorrect %", "drift": "drift $d_M$"}
METRIC_MD = {"correct": "correct %", "incorrect": "incorrect %", "drift": "drift"}
#: Fig. 9's line styles (the authors' ``mutationRateComparisons.m``) and colours.
STYLE = {"udhm": ("--", "#3b4cc0"), "seeding": (":", "#1fa187"), "combined": ("-", "#e08a00")}


def pyplot():
    """matplotlib's pyplot on the Agg backend (:func:`udqd.pictures.pyplot`)."""
    from ..pictures import pyplot

    return pyplot()


def tasks_of(df) -> list[str]:
    """The tasks that have rows in ``df``, in the reports' order."""
    return [t for t in TASK_ORDER if t in set(df["task"])] if len(df) else []


def num(v, metric) -> str:
    """A measured number as the tables write it (drift to 3 places, % to 1)."""
    if v is None or not np.isfinite(v):
        return "–"
    return f"{v:.3f}" if metric == "drift" else f"{v:.1f}"


def paper_num(v, metric) -> str:
    """A number of the paper as it prints it."""
    if v is None or not np.isfinite(v):
        return "–"
    return f"{v:.2f}" if metric == "drift" else f"{v:g}"


def pct(rate: float) -> str:
    """A mutation distance as the paper writes it (0.0001 → ``0.01 %``)."""
    return f"{100 * rate:.4g} %"


def distance_markdown(per, variants) -> str:
    """Per-distance medians with [25 %, 75 %] percentiles."""
    lines = ["| task | distance | variant | runs | correct % | incorrect % | drift |", "|---|---|---|---|---|---|---|"]
    for _, r in per[per["variant"].isin(variants)].iterrows():
        cells = [f"{num(r[m], m)} [{num(r[f'{m} 25%'], m)}, {num(r[f'{m} 75%'], m)}]" for m in METRICS]
        lines.append(f"| {r['task']} | {pct(r['mutation_rate'])} | {VARIANT_TITLES[r['variant']]} | {r['runs']} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def save(fig, out: Path, stem: str) -> list[Path]:
    """Write ``fig`` as ``stem.png`` and ``stem.svg`` (atomically) and close it."""
    plt = pyplot()
    paths = [atomic_savefig(fig, out / f"{stem}.png", dpi=110, bbox_inches="tight"),
             atomic_savefig(fig, out / f"{stem}.svg", bbox_inches="tight")]
    plt.close(fig)
    return paths


def distance_figure(per, base, ks, tasks, *, variants=("udhm", "seeding", "combined")):
    """Fig. 9: per task a row of three panels (correct %, incorrect %,
    drift) against the mutation distance (log axes as the paper's); lines
    are medians, ▼/▲ the 25/75 % percentiles, the grey dotted line the
    no-selection baseline, asterisks the KS test combined vs seeding."""
    plt = pyplot()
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
            distance_axes(ax, p, task, m, legend=j == 0)
    fig.tight_layout()
    return fig


def figure_legend(fig, axes) -> None:
    """One legend under the figure for every line label on any of its
    ``axes`` (a label that only one task's panels draw is listed too)."""
    entries = {}
    for ax in np.ravel(axes):
        for handle, label in zip(*ax.get_legend_handles_labels()):
            entries.setdefault(label, handle)
    fig.legend(list(entries.values()), list(entries), loc="lower center", ncol=4, fontsize=8, frameon=False)


def distance_axes(ax, p, task, m, legend):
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


def settings_md(df) -> str:
    """The protocol of ``df``'s runs, one line per task: replicates, exits,
    budgets, weights, exit rule, version, runs and run time; and the BLAS
    kernels their models were computed with."""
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
    parts.append(blas_md(df))
    return "\n".join(parts) + "\n"


def blas_md(df) -> str:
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


def first_goal_md(df, group) -> str:
    """Medians under the authors' exit rule, when the runs measured it."""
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
                     + f" | {num(quantiles(g['correct_first_goal'])[0], 'correct')} | "
                     f"{num(quantiles(g['incorrect_first_goal'])[0], 'incorrect')} |")
    return "\n".join(lines) + "\n"


_MOVED = {"write_table1": "table1", "write_penalty_sweep": "penalty-sweep", "write_mutation_sweep": "mutation-sweep",
          "write_behaviour": "behaviour"}


def __getattr__(name):
    # The writers moved to their experiments' modules; the old names keep working.
    if name in _MOVED:
        import warnings

        from .registry import get

        warnings.warn(f"udqd.experiments.report.{name} moved: use udqd.experiments.registry.get("
                      f"{_MOVED[name]!r}).write", DeprecationWarning, stacklevel=2)
        return get(_MOVED[name]).write
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
