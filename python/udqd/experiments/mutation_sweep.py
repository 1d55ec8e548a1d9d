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

from pathlib import Path

from .._io import atomic_write_text
from . import report
from .registry import Experiment
from .runs import RunSpec, budget, check_replicates, check_task, paper_settings
from .stats import METRICS, ks_table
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


# -- the report ------------------------------------------------------------


def ks_markdown(ks) -> str:
    lines = ["| task | distance | correct: D, p | incorrect: D, p | drift: D, p |", "|---|---|---|---|---|"]
    for _, r in ks.iterrows():
        cells = [f"{r[f'{m} D']:.2f}, {r[f'{m} p']:.3g} {r[f'{m} sig']}".rstrip() for m in METRICS]
        lines.append(f"| {r['task']} | {report.pct(r['mutation_rate'])} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"



def write_report(df, out) -> list[Path]:
    """``mutation_sweep.md`` and ``mutation_sweep.png``/``.svg`` (Fig. 9)."""
    out = Path(out)
    tasks = report.tasks_of(df)
    per, base, ks = summarize(df)
    md = [
        "# Mutation-distance sweep (paper Fig. 9)", "",
        report.settings_md(df),
        "Medians over the runs with [25 %, 75 %] percentiles. The no-selection baseline (variant none at the "
        "task's paper mutation rate) is the grey dotted line in the figure.", "",
        report.distance_markdown(per, ["udhm", "seeding", "combined"]),
        "Baseline (no selection):", "",
        report.distance_markdown(base, ["none"]),
        "## Two-sample Kolmogorov–Smirnov test, combined vs seeding", "",
        "`scipy.stats.ks_2samp` over the runs at each distance; * p < 0.05, ** p < 0.005.", "",
        ks_markdown(ks),
        report.first_goal_md(df, ("task", "mutation_rate", "variant")),
        "![Fig. 9](mutation_sweep.png)", "",
    ]
    written = [atomic_write_text(out / "mutation_sweep.md", "\n".join(md))]
    written += report.save(report.distance_figure(per, base, ks, tasks), out, "mutation_sweep")
    return written




def _options(p) -> None:
    from .options import add_penalty_weight

    add_penalty_weight(p)


def _specs_of(args, task: str) -> list:
    from .options import common, penalty_weight

    c = common(args)
    return specs(task, c.pop("replicates"), **c, **penalty_weight(args))


EXPERIMENT = Experiment("mutation-sweep", "the mutation-distance sweep (Fig. 9) with KS tests combined vs seeding",
                        specs=_specs_of, write=write_report, options=_options)
