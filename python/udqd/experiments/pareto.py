"""The Pareto penalty against the weighted one and the weight-free rules,
on Table 1's protocol at the distance the paper's text states.

Per replicate and exit, the combined variants (seeding + steering) with
the paper's weighted penalty at the task's w_p (``combined``, Table 1's
run), the weight-free feasibility and drift-first rules
(``combined-feasibility``, ``combined-drift-first``, the behaviour
comparison's genome runs) and the Pareto cells of :mod:`udqd.pareto`
(``combined-pareto``: per cell the non-dominated set of (objective, drift),
at most 8 by crowding distance, the archive showing the least-drift member
within 25 % of the cell's best objective). Reported: correct %, incorrect
%, drift, and the median raw objective of the correct elites, since a
penalty trades quality for adherence; for the Pareto cells also how many
cells hold a correct member anywhere in their front.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._io import atomic_write_text
from . import report
from .jobs import (Job, labelled_variants, median_objective, model_settings, parse_variant_label, projection_model,
                   session)
from .registry import Experiment
from .runs import RunSpec, budget, check_replicates, check_task, paper_settings
from .stats import METRICS, quantiles
from .table1 import SINGLE_DISTANCE

#: The steering rules compared (all with seeding), Pareto last.
VARIANTS = ("combined", "combined-feasibility", "combined-drift-first", "combined-pareto")
TITLES = {"combined": "weighted (paper w_p)", "combined-feasibility": "weight-free: feasibility",
          "combined-drift-first": "weight-free: drift-first", "combined-pareto": "Pareto cells"}
#: The paper's Table 1 combined figures (its aggregation over 4 distances).
PAPER_COMBINED = {("planning", "correct"): 72, ("planning", "incorrect"): 7, ("planning", "drift"): 0.00,
                  ("control", "correct"): 60, ("control", "incorrect"): 36, ("control", "drift"): 0.02}


def specs(task: str, replicates=6, *, exits=None, variants=VARIANTS, quick=False, generations=None,
          generations_after=None, penalty_weight=None, seed=0, exit_rule="crossing", capacity=None,
          tolerance=None) -> list:
    """The comparison's runs for one task: :class:`RunSpec` s for the
    scalar rules (shared with Table 1 and the behaviour comparison in one
    folder) and a :class:`Job` per Pareto run; ``quick``: the first
    selection only. A variant named as ``"combined (behaviour model)"``
    models the selection on behaviour (a maze task's:
    :func:`~udqd.experiments.jobs.variant_label`)."""
    from .. import pareto
    from .selections import exits as task_exits

    name = check_task(task)
    exits = (task_exits(name)[:1] if quick else task_exits(name)) if exits is None else tuple(exits)
    g, a = budget(name, quick=quick, generations=generations, generations_after=generations_after)
    w = paper_settings(name).penalty_weight if penalty_weight is None else float(penalty_weight)
    rate = SINGLE_DISTANCE[name]
    params = {"capacity": pareto.CAPACITY if capacity is None else int(capacity),
              "tolerance": pareto.TOLERANCE if tolerance is None else float(tolerance)}
    models = [model_settings(name, v) for v in variants]
    out = []
    for r in check_replicates(replicates):
        for e in exits:
            for m in models:
                model = dict(space=m["space"], descriptor=m["descriptor"])
                if m["variant"] == "combined-pareto":
                    out.append(Job("pareto", name, r, e, m["variant"], g, a, rate, w, ("run",), params=params,
                                   seed=seed, exit_rule=exit_rule, **model))
                else:
                    out.append(RunSpec(name, r, e, m["variant"], g, a, rate, w, seed=seed, exit_rule=exit_rule,
                                       **model))
    return out


def run_job(job: Job, state: dict, projection: dict) -> list[dict]:
    """One Pareto run: the user's selection, the fronts, the continuation."""
    from .. import pareto
    from ..metrics import selection_metrics
    from .selections import selector

    s = session(job, state)
    user = selector(job.task, job.exit)
    mask = user(s.archive)
    if not mask.any() or mask.all():
        raise ValueError(f"replicate {job.replicate}: selection {job.exit} holds {int(mask.sum())} of {len(mask)}")
    dec = s.select(mask, variant=job.variant, space=job.space, model=projection_model(projection))
    # The session made fronts of the default size; these are the job's.
    cells = pareto.attach(s, int(job.param("capacity")), float(job.param("tolerance")))
    s.illuminate(job.generations_after, progress=False)
    m = selection_metrics(s.archive, user, dec)
    row = {"label": "run", "correct": m["correct"], "incorrect": m["incorrect"], "drift": m["drift"],
           "elites": m["elites"], "selected": int(mask.sum()), "objective": median_objective(s.archive, user)}
    # What the fronts hold beyond what the archive shows.
    members = cells.members()
    hit = _member_hits(s.archive, user, members)
    row["front_correct"] = 100.0 * len(np.unique(members["cell"][hit])) / int(s.archive.cells)
    row["front_size"] = float(np.mean(cells.sizes()))
    return [row]


def _member_hits(archive, user, members) -> np.ndarray:
    """Which front members the user's rule matches (scored as an archive
    of their own would be)."""
    if getattr(user, "ring", None) is not None:  # a ring exit
        return members["exits"][:, user.ring - 1] == user.exit
    if getattr(user, "field", None) is not None:  # a property above the selection's threshold
        v = np.asarray(members[user.field], np.float64)
        v = v if user.column is None else v[:, int(user.column)]
        return v >= user.threshold
    raise ValueError(f"cannot score front members by {user!r}")


# -- summary and report ------------------------------------------------------


def summarize(df):
    """Per task, variant and metric (correct, incorrect, drift, objective):
    median [25 %, 75 %] over the runs, and the runs."""
    import pandas as pd

    if not len(df):
        return pd.DataFrame()
    df = labelled_variants(df)
    rows = []
    for (task, v), g in df.groupby(["task", "variant"], sort=False):
        row = {"task": task, "variant": v, "runs": len(g)}
        for m in METRICS + ("objective",):
            row[m], row[f"{m} 25%"], row[f"{m} 75%"] = quantiles(g[m])
        if "front_correct" in g and g["front_correct"].notna().any():
            row["front_correct"] = quantiles(g["front_correct"])[0]
            row["front_size"] = float(np.nanmedian(g["front_size"]))
        rows.append(row)
    out = pd.DataFrame(rows)
    # The genome model's rules first, then the behaviour model's, each in VARIANTS' order.
    def rank(label):
        space, v = parse_variant_label(label)
        return (space == "behaviour", VARIANTS.index(v) if v in VARIANTS else len(VARIANTS))

    out["_o"] = out["variant"].map(rank)
    return out.sort_values(["task", "_o"]).drop(columns="_o").reset_index(drop=True)


def rule_title(label: str) -> str:
    """A rule's column title: :data:`TITLES`, and the model when it is the behaviour one."""
    space, v = parse_variant_label(label)
    return TITLES.get(v, v) + (", behaviour model" if space == "behaviour" else "")


def figure(summary, tasks):
    """Per task: median correct % against the median objective of the
    correct elites, one marker per rule (the quality–adherence trade); a
    rule keeps its colour and marker on both models, hollow on the
    behaviour model."""
    plt = report.pyplot()
    fig, axes = plt.subplots(1, len(tasks), figsize=(5.5 * len(tasks), 5.0), squeeze=False)
    markers = dict(zip(VARIANTS, ("o", "s", "D", "*")))
    cmap = plt.get_cmap("tab10")
    for ax, task in zip(axes[0], tasks):
        t = summary[summary["task"] == task]
        for _, r in t.iterrows():
            space, v = parse_variant_label(r["variant"])
            colour = cmap(VARIANTS.index(v) % 10 if v in VARIANTS else len(VARIANTS))
            ax.errorbar(r["objective"], r["correct"],
                        xerr=[[r["objective"] - r["objective 25%"]], [r["objective 75%"] - r["objective"]]],
                        yerr=[[r["correct"] - r["correct 25%"]], [r["correct 75%"] - r["correct"]]],
                        marker=markers.get(v, "x"), ms=10, capsize=3, lw=1, color=colour,
                        markerfacecolor="white" if space == "behaviour" else colour, markeredgewidth=2,
                        label=rule_title(r["variant"]))
        ax.set_ylim(0, 100)
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("median objective of the correct elites (lower is better)")
        ax.set_ylabel("correct %")
        ax.set_title(report.TASK_TITLES[task])
    report.figure_legend(fig, axes)
    fig.tight_layout(rect=(0, 0.14, 1, 1))
    return fig


def _fmt(v, metric) -> str:
    if metric != "objective":
        return report.num(v, metric)
    return f"{v:.0f}" if np.isfinite(v) else "–"


def write_report(df, out) -> list[Path]:
    """``pareto.md`` and ``pareto.png``/``.svg``."""
    out = Path(out)
    tasks = report.tasks_of(df)
    s = summarize(df)
    md = ["# A Pareto penalty (multi-objective cells)", "", report.settings_md(df)]
    params = df[df["variant"] == "combined-pareto"]
    if len(params):
        md += [f"Pareto cells: at most {int(params['capacity'].iloc[0])} members per cell (crowding distance), the "
               f"archive showing the least-drift member within {100 * params['tolerance'].iloc[0]:g} % of the "
               "cell's best objective; parents are drawn from the shown members.", ""]
    for task in tasks:
        t = s[s["task"] == task]
        lines = ["| | " + " | ".join(rule_title(v) for v in t["variant"]) + " | paper, combined |",
                 "|---" * (len(t) + 2) + "|"]
        for m in METRICS + ("objective",):
            cells = [f"{_fmt(r[m], m)} [{_fmt(r[m + ' 25%'], m)}, {_fmt(r[m + ' 75%'], m)}]"
                     for _, r in t.iterrows()]
            paper = report.paper_num(PAPER_COMBINED.get((task, m)), m) if m != "objective" else "–"
            title = "objective of the correct elites" if m == "objective" else report.METRIC_MD[m]
            lines.append(f"| {title} | " + " | ".join(cells) + f" | {paper} |")
        lines.append("| runs | " + " | ".join(str(r["runs"]) for _, r in t.iterrows()) + " | |")
        md += [f"## {report.TASK_TITLES[task]} (mutation {report.pct(SINGLE_DISTANCE[task])})", "",
               "Medians [25 %, 75 %] over the runs; the paper's column is its Table 1 combined figure (mean over "
               "four distances).", "", "\n".join(lines), ""]
        for _, r in t.iterrows():
            fronts = r.get("front_correct", np.nan)
            if parse_variant_label(r["variant"])[1] == "combined-pareto" and np.isfinite(fronts):
                md += [f"{rule_title(r['variant'])}: the fronts hold a correct member in {fronts:.1f} % of the cells "
                       f"(median), against {r['correct']:.1f} % shown; {r['front_size']:.1f} members per front on "
                       "average.", ""]
    md += ["![Pareto](pareto.png)", ""]
    written = [atomic_write_text(out / "pareto.md", "\n".join(md))]
    written += report.save(figure(s, tasks), out, "pareto")
    return written


def _specs_of(args, task):
    from .options import common, penalty_weight, subset

    c = common(args)
    return specs(task, c.pop("replicates"), **c, **penalty_weight(args), **subset(args, exits="exits", variants="variants"))


def _options(p):
    from .options import add_exits, add_penalty_weight, add_variants

    add_penalty_weight(p)
    add_exits(p)
    add_variants(p, VARIANTS, "all", behaviour=True)


EXPERIMENT = Experiment("pareto", "Pareto cells of (objective, drift) against the weighted penalty and the "
                        "weight-free rules, Table 1's protocol at the paper's stated distance", specs=_specs_of,
                        write=write_report, options=_options, headline=True)
