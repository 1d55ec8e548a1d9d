"""Chains of decisions: how many can a variant keep the archive inside?

The paper leaves open "the limits of the efficacy for multiple decisions".
Here a designer narrows down in four steps, each followed by the paper's
continuation budget under every decision made so far:

1. the elites that leave ring 1 through exit e1 (the job's ``exit``);
2. among them, those that leave ring 2 through e2;
3. then ring 3's exit e3;
4. then the shorter half (raw objective at most the median of the
   selection, the threshold fixed when selecting).

e2 and e3 are the exits most of the current selection takes (the one a
designer sees most of; ties to the lower exit). After each step the
archive is measured against the conjunction of the active decisions
(correct %, incorrect %, the median over the elites of their largest drift
from any decision, coverage) and against each decision alone (correct %).
A chain whose selection is empty stops (no elite of the selection leaves
the next ring, or none is left): its later steps have correct 0 and
say so (``stopped``); a selection of
every elite deselects nothing, so no model is fit and the search goes on
under the earlier decisions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._io import atomic_write_text
from ..users import ExitSelector
from . import report
from .jobs import (BEHAVIOUR_DESCRIPTOR, All, AtMost, Job, labelled_variants, measure, median_objective,
                   projection_model, session, variant_label)
from .registry import Experiment
from .runs import budget, check_replicates, check_task, paper_settings
from .stats import quantiles

STEPS = 4
LABELS = tuple(f"step{k}" for k in range(1, STEPS + 1))
#: The ways to act on the chain compared: (space, variant); the behaviour
#: model with the descriptor that works best per task
#: (:data:`~udqd.experiments.jobs.BEHAVIOUR_DESCRIPTOR`).
COMBINATIONS = (
    ("genome", "none"), ("genome", "udhm"), ("genome", "seeding"), ("genome", "combined"),
    ("genome", "combined-feasibility"), ("genome", "combined-drift-first"), ("behaviour", "combined"),
)
#: ``--quick``: one ring-1 exit, the baseline, the paper's combined and drift-first.
QUICK_COMBINATIONS = (("genome", "none"), ("genome", "combined"), ("genome", "combined-drift-first"))
STEP_TITLES = {1: "ring 1 exit e1", 2: "+ ring 2 exit e2", 3: "+ ring 3 exit e3", 4: "+ the shorter half"}


def specs(task: str, replicates=6, *, exits=None, combinations=None, quick=False, generations=None,
          generations_after=None, penalty_weight=None, seed=0, exit_rule="crossing") -> list:
    """The chains for one maze task: replicates × ring-1 exits (default
    1, 2, 3; ``quick``: 1) × combinations (default :data:`COMBINATIONS`;
    ``quick``: :data:`QUICK_COMBINATIONS`)."""
    exits = ((1,) if quick else (1, 2, 3)) if exits is None else tuple(exits)
    combinations = (QUICK_COMBINATIONS if quick else COMBINATIONS) if combinations is None else tuple(combinations)
    name = check_task(task)
    if name == "airfoil":
        raise ValueError("chains of exits need a maze task (planning or control)")
    g, a = budget(name, quick=quick, generations=generations, generations_after=generations_after)
    p = paper_settings(name)
    w = p.penalty_weight if penalty_weight is None else float(penalty_weight)
    return [Job("decisions", name, r, e, v, g, a, p.mutation_rate, w, LABELS, seed=seed, space=sp,
                descriptor=BEHAVIOUR_DESCRIPTOR[name] if sp == "behaviour" else "arc", exit_rule=exit_rule)
            for r in check_replicates(replicates) for e in exits for sp, v in combinations]


def _most_common_exit(archive, ring: int, among: np.ndarray) -> int | None:
    """The ring-``ring`` exit most of the elites ``among`` take (None when
    none of them leaves that ring)."""
    exits = archive.data("dict", fields=["exits"])["exits"][among, ring - 1]
    exits = exits[exits > 0]
    if not len(exits):
        return None
    values, counts = np.unique(exits, return_counts=True)
    return int(values[np.argmax(counts)])


def run_job(job: Job, state: dict, projection: dict) -> list[dict]:
    """The chain: decide, continue, measure, four times."""
    s = session(job, state)
    model = projection_model(projection)  # the first iteration's, shared by the replicate's chains
    criteria, decisions, rows, chosen = [], [], [], []
    stopped = False
    for step in range(1, STEPS + 1):
        selected = np.nan  # the elites of the conjunction when the designer decides
        if not stopped:
            arch = s.archive
            current = All(criteria)(arch) if criteria else np.ones(len(arch), bool)
            if step == 1:
                crit = ExitSelector(job.exit, 1)
            elif step <= 3:
                e = _most_common_exit(arch, step, current) if current.any() else None
                crit = None if e is None else ExitSelector(e, step)
            else:
                raw = arch.data("dict", fields="raw_objective")[current]
                crit = AtMost(float(np.median(raw))) if len(raw) else None
            if crit is None:
                stopped = True
            else:
                criteria.append(crit)
                chosen.append(getattr(crit, "exit", getattr(crit, "threshold", None)))
                mask = All(criteria)(arch)
                selected = int(mask.sum())
                if not mask.any():
                    stopped = True
                elif not mask.all():
                    dec = s.select(mask, variant=job.variant, space=job.space, model=model if step == 1 else None)
                    decisions.append(dec)
                if not stopped:
                    s.illuminate(job.generations_after, progress=False)
        arch = s.archive
        row = {"label": f"step{step}", "step": step, "stopped": stopped, "decisions": len(criteria),
               "selected": selected}
        row.update(measure(arch, All(criteria), decisions))
        row["objective"] = median_objective(arch, All(criteria))
        if stopped:  # no elite meets the decisions this step asks for
            row.update(correct=0.0, incorrect=row["coverage"], objective=np.nan)
        for j in range(1, STEPS + 1):
            row[f"correct_d{j}"] = (measure(arch, criteria[j - 1])["correct"] if j <= len(criteria) else np.nan)
        for j, c in enumerate(chosen, 1):
            row[f"choice_d{j}"] = float(c)
        rows.append(row)
    return rows


# -- summary and report ------------------------------------------------------


def summarize(df):
    """Per task, combination and step: chains, stopped chains, medians
    [25 %, 75 %] of correct/incorrect/drift against the conjunction, the
    median coverage, the median correct % of each decision alone, the
    median objective of the correct elites, and the median share of the
    cells the conjunction held when the designer decided."""
    import pandas as pd

    if not len(df):
        return pd.DataFrame()
    df = df.assign(combination=labelled_variants(df)["variant"])
    order = {variant_label(*c): i for i, c in enumerate(COMBINATIONS)}
    rows = []
    for (task, combo, step), g in df.groupby(["task", "combination", "step"], sort=True):
        row = {"task": task, "combination": combo, "step": int(step), "chains": len(g),
               "stopped": int(g["stopped"].astype(bool).sum())}
        for m in ("correct", "incorrect", "drift", "coverage"):
            row[m], row[f"{m} 25%"], row[f"{m} 75%"] = quantiles(g[m])
        for j in range(1, STEPS + 1):
            row[f"correct_d{j}"] = quantiles(g[f"correct_d{j}"])[0] if f"correct_d{j}" in g else np.nan
        row["objective"] = quantiles(g["objective"])[0]
        # The selection's share of the cells when deciding (cells = elites / coverage).
        row["selected"] = quantiles(g["selected"] * g["coverage"] / g["elites"])[0] if "selected" in g else np.nan
        rows.append(row)
    out = pd.DataFrame(rows)
    out["_o"] = out["combination"].map(order)
    return out.sort_values(["task", "_o", "step"]).drop(columns="_o").reset_index(drop=True)


def holds(summary, *, threshold=50.0) -> dict:
    """Per (task, combination) the last step after which the median archive
    is still mostly inside the conjunction: correct % of the filled cells
    (correct / coverage) at least ``threshold`` % (0: not even after the
    first decision)."""
    out = {}
    for (task, combo), g in summary.groupby(["task", "combination"], sort=False):
        share = 100.0 * g["correct"] / g["coverage"].where(g["coverage"] > 0)
        ok = list((share >= threshold).to_numpy())
        k = 0
        while k < len(ok) and ok[k]:
            k += 1
        out[(task, combo)] = k
    return out


def _table(summary, task) -> str:
    lines = ["| variant | step | chains (stopped) | selected % when deciding | correct % | incorrect % | drift | "
             "coverage % | correct % per decision alone (1, 2, 3, 4) | objective of the correct elites |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for _, r in summary[summary["task"] == task].iterrows():
        cells = [f"{report.num(r[m], m)} [{report.num(r[f'{m} 25%'], m)}, {report.num(r[f'{m} 75%'], m)}]"
                 for m in ("correct", "incorrect", "drift")]
        alone = ", ".join(report.num(r[f"correct_d{j}"], "correct") for j in range(1, int(r["step"]) + 1))
        obj = f"{r['objective']:.0f}" if np.isfinite(r["objective"]) else "–"
        lines.append(f"| {r['combination']} | {int(r['step'])}: {STEP_TITLES[int(r['step'])]} | {r['chains']} "
                     f"({r['stopped']}) | {report.num(r['selected'], 'correct')} | " + " | ".join(cells) +
                     f" | {report.num(r['coverage'], 'correct')} | {alone} | {obj} |")
    return "\n".join(lines) + "\n"


def figure(summary, tasks):
    """Per task: correct % and incorrect % against the conjunction, and
    coverage, after each decision, one line per variant; dashed beside
    correct %, the conjunction's share when the designer decided (where
    the runs recorded it), what the continuation started from."""
    plt = report.pyplot()
    fig, axes = plt.subplots(len(tasks), 3, figsize=(13, 3.6 * len(tasks) + 0.8), squeeze=False)
    cmap = plt.get_cmap("tab10")
    # One colour per variant, the same in every task's panels.
    colours = {combo: cmap(c % 10) for c, combo in enumerate(dict.fromkeys(summary["combination"]))}
    for i, task in enumerate(tasks):
        t = summary[summary["task"] == task]
        for combo in dict.fromkeys(t["combination"]):
            g = t[t["combination"] == combo]
            for j, m in enumerate(("correct", "incorrect", "coverage")):
                axes[i, j].plot(g["step"], g[m], marker="o", color=colours[combo], lw=2, label=combo)
            if "selected" in g and g["selected"].notna().any():
                axes[i, 0].plot(g["step"], g["selected"], "--", marker=".", color=colours[combo], lw=1,
                                label=f"{combo}: selected when deciding")
        for j, m in enumerate(("correct % (conjunction)", "incorrect % (conjunction)", "coverage %")):
            ax = axes[i, j]
            ax.set_xticks(range(1, STEPS + 1))
            ax.set_ylim(0, 100)
            ax.grid(True, alpha=0.3)
            ax.set_xlabel("decisions made")
            ax.set_ylabel(m)
            ax.set_title(f"{report.TASK_TITLES[task]}: {m}")
    report.figure_legend(fig, axes)
    fig.tight_layout(rect=(0, 0.8 / (3.6 * len(tasks) + 0.8), 1, 1))
    return fig


def _protocol(df) -> str:
    parts = []
    for task, g in df.groupby("task"):
        combos = sorted(set(zip(g["space"], g["variant"])), key=lambda c: COMBINATIONS.index(c)
                        if c in COMBINATIONS else 99)
        parts.append(f"- {report.TASK_TITLES[task]}: {g['replicate'].nunique()} replicates × ring-1 exits "
                     f"{sorted(g['exit'].unique().tolist())}, {len(combos)} variants; first iteration "
                     f"{int(g['generations'].iloc[0])} generations, then {int(g['generations_after'].iloc[0])} "
                     f"after each decision, mutation {report.pct(g['mutation_rate'].iloc[0])}, w_p "
                     f"{g['penalty_weight'].iloc[0]:g}, seed {int(g['seed'].iloc[0])}, udqd {g['version'].iloc[0]}; "
                     f"{len(g) // STEPS} chains, {g['seconds'].sum():.0f} s of run time")
    return "\n".join(parts) + "\n" + report.blas_md(df) + "\n"


def write_report(df, out) -> list[Path]:
    """``decisions.md`` and ``decisions.png``/``.svg``."""
    out = Path(out)
    tasks = report.tasks_of(df)
    summary = summarize(df)
    held = holds(summary) if len(summary) else {}
    md = ["# Chains of decisions", "", _protocol(df),
          "A designer narrows down in four decisions (ring 1 exit e1; then ring 2's exit e2 and ring 3's e3, the "
          "exits most of the current selection takes; then the shorter half of the selection), each followed by "
          "the continuation budget under all decisions so far. Correct % and incorrect % are of all cells, "
          "against the conjunction of the decisions made; drift is the median over the elites of their largest "
          "drift from any decision; medians [25 %, 75 %] over the chains. Selected % when deciding is the "
          "conjunction's share of all cells in the archive the designer decided on (– where a run did not record "
          "it): what the continuation starts from. A stopped chain found its selection empty. The behaviour model uses the arc-length descriptor in planning and the multiscale one in "
          "control.", ""]
    md += ["## How long each variant holds the archive inside the selection", "",
           "The last decision after which at least half of the filled cells (median) are inside the "
           "conjunction:", "", "| task | variant | decisions held |", "|---|---|---|"]
    md += [f"| {report.TASK_TITLES[t]} | {c} | {k} of {STEPS} |" for (t, c), k in held.items()]
    md.append("")
    for task in tasks:
        md += [f"## {report.TASK_TITLES[task]}", "", _table(summary, task)]
    md += ["![decisions](decisions.png)", ""]
    written = [atomic_write_text(out / "decisions.md", "\n".join(md))]
    written += report.save(figure(summary, tasks), out, "decisions")
    return written


def _specs_of(args, task):
    from .options import common, penalty_weight, subset

    c = common(args)
    extra = dict(penalty_weight(args), **subset(args, exits="exits"))
    if getattr(args, "variants", None):
        extra["combinations"] = tuple(c2 for c2 in COMBINATIONS if variant_label(*c2) in args.variants)
    return specs(task, c.pop("replicates"), **c, **extra)


def _options(p):
    from .options import add_exits, add_penalty_weight, add_variants

    add_penalty_weight(p)
    add_exits(p)
    add_variants(p, [variant_label(*c) for c in COMBINATIONS], "all; --quick: none, combined, combined-drift-first")


EXPERIMENT = Experiment("decisions", "chains of 1 to 4 decisions (ring 1, 2, 3 exits, the shorter half): how many "
                        "each variant keeps the archive inside", specs=_specs_of, write=write_report,
                        options=_options, headline=True)
