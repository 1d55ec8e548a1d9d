"""Taking a decision back: does the archive return to what the first
decision alone gives, and how fast?

The paper: "the effect of such an act [retraction] on QD search is
unknown". Per replicate and ring-1 exit e1: decision 1 selects the elites
leaving ring 1 through e1, and the search continues for the paper's
budget; then the archive branches.

* **retracted**: decision 2 selects, among them, those leaving ring 2
  through the exit most of them take; the search continues for the budget
  under both; then decision 2 is taken back (:meth:`DesignSession.retract`)
  and the search continues for the budget again.
* **never**: the same generations under decision 1 alone.

Both branches are measured against decision 1 alone (correct %, incorrect
%, the median drift from decision 1, coverage), and against decision 2's
conjunction (correct %), every 256 generations of the last budget (and
when decision 2 is taken back). A seeding cannot be taken back: the
elites it removed are gone, which is what the seeding variants show.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._io import atomic_write_text
from ..users import ExitSelector
from . import report
from .jobs import All, Job, labelled_variants, measure, model_settings, projection_model, session
from .registry import Experiment
from .runs import budget, check_replicates, check_task, paper_settings
from .stats import quantiles

#: Generations between two measurements of the last budget.
EVERY = 256
VARIANTS = ("udhm", "combined", "combined-feasibility", "combined-drift-first")
ARMS = ("retracted", "never")


def checkpoints(generations_after: int, every: int = EVERY) -> tuple[int, ...]:
    """Generations after the retraction at which the branches are
    measured: 0, every, 2·every, ... and the budget itself."""
    g = list(range(0, int(generations_after) + 1, max(int(every), 1)))
    if g[-1] != int(generations_after):
        g.append(int(generations_after))
    return tuple(g)


def specs(task: str, replicates=6, *, exits=None, variants=None, quick=False, generations=None,
          generations_after=None, penalty_weight=None, seed=0, exit_rule="crossing", every=None) -> list:
    """The retraction runs of one maze task: replicates × ring-1 exits
    (default 1, 2, 3; ``quick``: 1) × variants (default :data:`VARIANTS`;
    ``quick``: combined); measured every ``every`` generations (default
    256; ``quick``: a quarter of the budget). A variant named as
    ``"combined (behaviour model)"`` models both decisions on behaviour
    (:func:`~udqd.experiments.jobs.variant_label`)."""
    exits = ((1,) if quick else (1, 2, 3)) if exits is None else tuple(exits)
    variants = (("combined",) if quick else VARIANTS) if variants is None else tuple(variants)
    name = check_task(task)
    if name == "airfoil":
        raise ValueError("a ring-2 decision needs a maze task (planning or control)")
    g, a = budget(name, quick=quick, generations=generations, generations_after=generations_after)
    every = (max(a // 4, 1) if quick else EVERY) if every is None else int(every)
    labels = tuple(f"{arm}-{t}" for arm in ARMS for t in checkpoints(a, every))
    p = paper_settings(name)
    w = p.penalty_weight if penalty_weight is None else float(penalty_weight)
    models = [model_settings(name, v) for v in variants]
    return [Job("retraction", name, r, e, m["variant"], g, a, p.mutation_rate, w, labels, params={"every": every},
                seed=seed, space=m["space"], descriptor=m["descriptor"], exit_rule=exit_rule)
            for r in check_replicates(replicates) for e in exits for m in models]


def _ring2_exit(archive, among) -> int | None:
    exits = archive.data("dict", fields=["exits"])["exits"][among, 1]
    exits = exits[exits > 0]
    if not len(exits):
        return None
    values, counts = np.unique(exits, return_counts=True)
    return int(values[np.argmax(counts)])


def _row(s, arm, t, first, d1, second) -> dict:
    row = {"label": f"{arm}-{t}", "arm": arm, "since_retraction": int(t)}
    row.update(measure(s.archive, first, [d1]))
    row["correct_d2"] = measure(s.archive, second)["correct"] if second is not None else np.nan
    return row


def _continue(s, arm, every, total, first, d1, second) -> list[dict]:
    rows = [_row(s, arm, 0, first, d1, second)]
    done = 0
    while done < total:
        step = min(every, total - done)
        s.illuminate(step, progress=False)
        done += step
        rows.append(_row(s, arm, done, first, d1, second))
    return rows


def run_job(job: Job, state: dict, projection: dict) -> list[dict]:
    from ..session import DesignSession

    every = int(job.param("every", EVERY))
    s = session(job, state)
    first = ExitSelector(job.exit, 1)
    mask = first(s.archive)
    if not mask.any() or mask.all():
        raise ValueError(f"replicate {job.replicate}: exit {job.exit} selects {int(mask.sum())} of {len(mask)} elites")
    d1 = s.select(mask, variant=job.variant, space=job.space, model=projection_model(projection))
    s.illuminate(job.generations_after, progress=False)
    branch = s.state()  # both arms go on from here
    rows = []
    among = first(s.archive)
    e2 = _ring2_exit(s.archive, among) if among.any() else None
    second = None if e2 is None else All([first, ExitSelector(e2, 2)])
    if second is not None:
        mask2 = second(s.archive)
        if mask2.any() and not mask2.all():
            d2 = s.select(mask2, variant=job.variant, space=job.space)
            s.illuminate(job.generations_after, progress=False)
            s.retract(d2)
        else:  # nothing to deselect: the decision would change nothing
            s.illuminate(job.generations_after, progress=False)
    else:
        s.illuminate(job.generations_after, progress=False)
    rows += _continue(s, "retracted", every, job.generations_after, first, d1, second)
    never = DesignSession.from_state(branch, s.task)
    never.map_elites.mutation_rate = job.mutation_rate
    d1n = never.decisions[0]
    never.illuminate(job.generations_after, progress=False)  # the generations decision 2 acted on
    rows += _continue(never, "never", every, job.generations_after, first, d1n, second)
    for r in rows:
        r["ring2_exit"] = np.nan if e2 is None else float(e2)
    return rows


# -- summary and report ------------------------------------------------------


def summarize(df):
    """Per task, variant, branch and generation since the retraction:
    runs and medians [25 %, 75 %] of correct/incorrect/drift against
    decision 1, coverage and correct % of decision 2's conjunction."""
    import pandas as pd

    if not len(df):
        return pd.DataFrame()
    df = labelled_variants(df)
    rows = []
    for (task, v, arm, t), g in df.groupby(["task", "variant", "arm", "since_retraction"], sort=True):
        row = {"task": task, "variant": v, "arm": arm, "since_retraction": int(t), "runs": len(g)}
        for m in ("correct", "incorrect", "drift", "coverage", "correct_d2"):
            row[m], row[f"{m} 25%"], row[f"{m} 75%"] = quantiles(g[m])
        rows.append(row)
    out = pd.DataFrame(rows)
    order = {v: i for i, v in enumerate(VARIANTS)}
    out["_o"] = out["variant"].map(lambda v: order.get(v, 99))
    return out.sort_values(["task", "_o", "arm", "since_retraction"]).drop(columns="_o").reset_index(drop=True)


def recovery(df):
    """Per task and variant: the median correct % against decision 1 of
    the retracted branch when decision 2 is taken back and at the end,
    the never branch's at the end, their gap at the end (pp), the first
    generation after which the retracted branch's median is within 5 pp of
    the never branch's at the same generation (NaN: never within), the
    coverage at the end, and the median correct % of decision 2's
    conjunction at the retraction and at the end of both branches (what
    the archive keeps of the decision taken back)."""
    import pandas as pd

    s = summarize(df)
    rows = []
    for (task, v), g in s.groupby(["task", "variant"], sort=False):
        back, never = (g[g["arm"] == arm].set_index("since_retraction") for arm in ARMS)
        r, n = back["correct"], never["correct"]
        both = r.index.intersection(n.index)
        close = [t for t in both if abs(r[t] - n[t]) <= 5.0]
        rows.append({"task": task, "variant": v, "runs": int(g["runs"].max()), "at retraction": r.iloc[0],
                     "retracted, end": r.iloc[-1], "never, end": n.iloc[-1], "gap at end": r.iloc[-1] - n.iloc[-1],
                     "within 5 pp from": float(min(close)) if close else np.nan,
                     "coverage retracted, end": back["coverage"].iloc[-1],
                     "coverage never, end": never["coverage"].iloc[-1],
                     "d2 at retraction": back["correct_d2"].iloc[0],
                     "d2 retracted, end": back["correct_d2"].iloc[-1],
                     "d2 never, end": never["correct_d2"].iloc[-1]})
    return pd.DataFrame(rows)


def figure(summary, tasks):
    """Per task: correct % against decision 1, correct % of decision 2's
    conjunction (what taking it back releases) and coverage against the
    generations since the retraction, solid the retracted branch, dotted
    the never branch, one colour per variant."""
    plt = report.pyplot()
    fig, axes = plt.subplots(len(tasks), 3, figsize=(15, 3.6 * len(tasks) + 0.6), squeeze=False)
    cmap = plt.get_cmap("tab10")
    # One colour per variant, the same in every task's panels.
    colours = {v: cmap(c % 10) for c, v in enumerate(dict.fromkeys(summary["variant"]))}
    for i, task in enumerate(tasks):
        t = summary[summary["task"] == task]
        for v in dict.fromkeys(t["variant"]):
            for arm, ls in (("retracted", "-"), ("never", ":")):
                g = t[(t["variant"] == v) & (t["arm"] == arm)]
                for j, m in enumerate(("correct", "correct_d2", "coverage")):
                    axes[i, j].plot(g["since_retraction"], g[m], ls, color=colours[v], lw=2,
                                    label=f"{v}, {'decision 2 taken back' if arm == 'retracted' else 'never made'}")
        for j, m in enumerate(("correct % (decision 1 alone)", "correct % (decisions 1 and 2)", "coverage %")):
            ax = axes[i, j]
            ax.set_ylim(0, 100)
            ax.grid(True, alpha=0.3)
            ax.set_xlabel("generations since decision 2 was taken back")
            ax.set_ylabel(m)
            ax.set_title(f"{report.TASK_TITLES[task]}: {m}")
    report.figure_legend(fig, axes)
    fig.tight_layout(rect=(0, 0.9 / (3.6 * len(tasks) + 0.6), 1, 1))
    return fig


def write_report(df, out) -> list[Path]:
    """``retraction.md`` and ``retraction.png``/``.svg``."""
    out = Path(out)
    tasks = report.tasks_of(df)
    s = summarize(df)
    rec = recovery(df)
    proto = []
    for task, g in labelled_variants(df).groupby("task"):
        proto.append(f"- {report.TASK_TITLES[task]}: {g['replicate'].nunique()} replicates × ring-1 exits "
                     f"{sorted(g['exit'].unique().tolist())}, variants {sorted(g['variant'].unique().tolist())}; "
                     f"first iteration {int(g['generations'].iloc[0])} generations, each budget "
                     f"{int(g['generations_after'].iloc[0])}, measured every {int(g['every'].iloc[0])}, mutation "
                     f"{report.pct(g['mutation_rate'].iloc[0])}, w_p {g['penalty_weight'].iloc[0]:g}, seed "
                     f"{int(g['seed'].iloc[0])}, udqd {g['version'].iloc[0]}; {len(g)} rows, "
                     f"{g['seconds'].sum():.0f} s of run time")
    lines = ["| task | variant | runs | correct % at retraction | retracted, end | never, end | gap at end (pp) | "
             "within 5 pp from generation | coverage % retracted / never, end | decisions 1 and 2: correct % at "
             "retraction → end / never, end |", "|---|---|---|---|---|---|---|---|---|---|"]
    for _, r in rec.iterrows():
        within = "not within" if not np.isfinite(r["within 5 pp from"]) else f"{r['within 5 pp from']:.0f}"
        lines.append(f"| {report.TASK_TITLES[r['task']]} | {r['variant']} | {r['runs']} | "
                     f"{report.num(r['at retraction'], 'correct')} | {report.num(r['retracted, end'], 'correct')} | "
                     f"{report.num(r['never, end'], 'correct')} | {r['gap at end']:+.1f} | {within} | "
                     f"{report.num(r['coverage retracted, end'], 'correct')} / "
                     f"{report.num(r['coverage never, end'], 'correct')} | "
                     f"{report.num(r['d2 at retraction'], 'correct')} → {report.num(r['d2 retracted, end'], 'correct')}"
                     f" / {report.num(r['d2 never, end'], 'correct')} |")
    detail = ["| task | variant | branch | generations | runs | correct % | incorrect % | drift | coverage % | "
              "correct % of decision 2's conjunction |", "|---|---|---|---|---|---|---|---|---|---|"]
    for _, r in s.iterrows():
        detail.append(f"| {report.TASK_TITLES[r['task']]} | {r['variant']} | {r['arm']} | {r['since_retraction']} | "
                      f"{r['runs']} | " + " | ".join(
                          f"{report.num(r[m], m)} [{report.num(r[f'{m} 25%'], m)}, {report.num(r[f'{m} 75%'], m)}]"
                          for m in ("correct", "incorrect", "drift")) +
                      f" | {report.num(r['coverage'], 'correct')} | {report.num(r['correct_d2'], 'correct')} |")
    md = ["# Taking a decision back", "", "\n".join(proto), report.blas_md(df), "",
          "Decision 1 selects ring 1's exit e1 and the search continues for the budget; then the archive "
          "branches. *Retracted*: decision 2 selects those of them that leave ring 2 through the exit most take, "
          "the search continues for the budget, decision 2 is taken back and the search continues for the budget "
          "again. *Never*: the same generations under decision 1 alone. Medians over the runs, against decision 1 "
          "alone; generations count from the retraction (in the never branch, from the same generation).", "",
          "## Does the archive return to what decision 1 alone gives?", "", "\n".join(lines), "",
          "![retraction](retraction.png)", "", "## Every measurement", "", "\n".join(detail), ""]
    written = [atomic_write_text(out / "retraction.md", "\n".join(md))]
    written += report.save(figure(s, tasks), out, "retraction")
    return written


def _specs_of(args, task):
    from .options import common, penalty_weight, subset

    c = common(args)
    return specs(task, c.pop("replicates"), **c, **penalty_weight(args), **subset(args, exits="exits", variants="variants"))


def _options(p):
    from .. import variants
    from .options import add_exits, add_penalty_weight, add_variants

    add_penalty_weight(p)
    add_exits(p)
    add_variants(p, variants.penalising(), ", ".join(VARIANTS) + "; --quick: combined", behaviour=True)


EXPERIMENT = Experiment("retraction", "take decision 2 of a chain back: correct % of decision 1 and coverage every "
                        "256 generations, against never having made it", specs=_specs_of, write=write_report,
                        options=_options, headline=True)
