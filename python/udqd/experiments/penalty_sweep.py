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

from pathlib import Path

import numpy as np

from .._io import atomic_write_text
from . import report
from .registry import Experiment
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


# -- the report ------------------------------------------------------------


def penalty_figure(ch, tasks):
    """Fig. 8: per task, Δ correct (pp), Δ incorrect (pp) and drift
    against w_p > 0 (log axis): every run as a dot, the median dotted, the
    mean solid."""
    plt = report.pyplot()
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
            ax.set_title(report.TASK_TITLES[task])
            if j == 0:
                ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def write_report(df, out) -> list[Path]:
    """``penalty_sweep.md`` and ``penalty_sweep.png``/``.svg`` (Fig. 8)."""
    out = Path(out)
    tasks = report.tasks_of(df)
    s = summarize(df)
    lines = ["| task | w_p | runs | Δ correct (pp) | Δ incorrect (pp) | drift |", "|---|---|---|---|---|---|"]
    for _, r in s.iterrows():
        cells = [f"{r[m]:.1f} [{r[f'{m} 25%']:.1f}, {r[f'{m} 75%']:.1f}]" for m in ("d_correct", "d_incorrect")]
        cells.append(f"{report.num(r['drift'], 'drift')} [{report.num(r['drift 25%'], 'drift')}, {report.num(r['drift 75%'], 'drift')}]")
        lines.append(f"| {r['task']} | {r['penalty_weight']:g} | {r['runs']} | " + " | ".join(cells) + " |")
    md = [
        "# Penalty-weight sweep (paper Fig. 8)", "",
        report.settings_md(df),
        "UDHM runs at mutation distance 5 %; changes against the w_p = 0 run of the same replicate "
        "(percentage points); medians [25 %, 75 %]. The paper chose w_p = 10 (planning) and 200 (control).", "",
        "\n".join(lines) + "\n",
        report.first_goal_md(df, ("task", "penalty_weight")),
        "![Fig. 8](penalty_sweep.png)", "",
    ]
    written = [atomic_write_text(out / "penalty_sweep.md", "\n".join(md))]
    written += report.save(penalty_figure(changes(df), tasks), out, "penalty_sweep")
    return written




def _specs_of(args, task: str) -> list:
    from .options import common

    c = common(args)
    return specs(task, c.pop("replicates"), **c)


EXPERIMENT = Experiment("penalty-sweep", "the penalty-weight sweep (Fig. 8): UDHM at w_p 0..500, 6 replicates",
                        specs=_specs_of, write=write_report)
