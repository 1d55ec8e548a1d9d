"""A designer who errs: what mislabelled elites do, and whether a second
round repairs them.

The paper: "the occasional misclassification by the user will cause
unexpected behavior, and multiple selection rounds might have to be
applied". Here the simulated user means to select ring-1 exit e (the
*intended* selection) but mislabels a fraction p of the elites, of two
kinds:

* ``uniform``: p of the elites, drawn uniformly, flipped (selected ↔ not);
* ``border``: the p of the elites nearest the selection's border on the
  similarity map (the smallest distance to an elite of the other class),
  flipped: where people err.

Round 1: the noisy selection of the first iteration's archive, the paper's
continuation budget. Round 2: the same user, as noisy, selects again from
the continued archive, and the search continues for the budget again. After
each round: correct %, incorrect % against the intended selection, and the
drift of the elites from a model of the intended selection (fit on the same
map), so drift says how far the search went from what was meant.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._io import atomic_write_text
from ..users import ExitSelector
from . import report
from .jobs import Job, labelled_variants, measure, model_settings, projection_model, session
from .registry import Experiment
from .runs import budget, check_replicates, check_task, paper_settings
from .stats import quantiles

RATES = (0.0, 0.05, 0.1, 0.2, 0.3)
KINDS = ("uniform", "border")
VARIANTS = ("combined",)
LABELS = ("round1", "round2")


def conditions(rates=RATES, kinds=KINDS) -> list[tuple[str, float]]:
    """(kind, p) pairs; p = 0 once (both kinds are the same user then)."""
    out = [("none", 0.0)] if 0.0 in rates else []
    return out + [(k, float(p)) for k in kinds for p in rates if p > 0]


def mislabel(mask, p: float, kind: str, coords=None, rng=None) -> np.ndarray:
    """``mask`` with round(p · n) of its entries flipped: drawn uniformly
    (``kind="uniform"``), or those nearest an elite of the other class on
    the map ``coords`` (n, 2) (``kind="border"``)."""
    from scipy.spatial import cKDTree

    m = np.asarray(mask, bool).copy()
    n = len(m)
    if not 0 <= p <= 1:
        raise ValueError(f"p must be in [0, 1], got {p!r}")
    k = int(round(p * n))
    if k == 0 or kind == "none":
        return m
    if kind == "uniform":
        rng = np.random.default_rng(rng)
        flip = rng.choice(n, size=k, replace=False)
    elif kind == "border":
        c = np.asarray(coords, dtype=np.float64)
        if c.shape != (n, 2):
            raise ValueError(f"coords must have shape ({n}, 2), got {c.shape}")
        if m.all() or not m.any():
            return m
        dist = np.empty(n)
        for cls in (True, False):  # distance to the nearest elite of the other class
            tree = cKDTree(c[m != cls])
            dist[m == cls] = tree.query(c[m == cls])[0]
        flip = np.argsort(dist, kind="stable")[:k]
    else:
        raise ValueError(f"kind must be one of {KINDS + ('none',)}, got {kind!r}")
    m[flip] = ~m[flip]
    return m


def specs(task: str, replicates=6, *, exits=None, variants=VARIANTS, rates=None, kinds=KINDS, quick=False,
          generations=None, generations_after=None, penalty_weight=None, seed=0, exit_rule="crossing") -> list:
    """The noisy-user runs of one maze task: replicates × ring-1 exits
    (default 1, 2, 3; ``quick``: 1) × variants × (kind, p) (default
    :data:`RATES`; ``quick``: 0 and 20 %). A variant named as
    ``"combined (behaviour model)"`` models the selection on behaviour
    (:func:`~udqd.experiments.jobs.variant_label`)."""
    exits = ((1,) if quick else (1, 2, 3)) if exits is None else tuple(exits)
    rates = ((0.0, 0.2) if quick else RATES) if rates is None else tuple(float(r) for r in rates)
    name = check_task(task)
    if name == "airfoil":
        raise ValueError("the noisy user's intended selection is a ring-1 exit: a maze task (planning or control)")
    g, a = budget(name, quick=quick, generations=generations, generations_after=generations_after)
    p = paper_settings(name)
    w = p.penalty_weight if penalty_weight is None else float(penalty_weight)
    models = [model_settings(name, v) for v in variants]
    return [Job("noisy_user", name, r, e, m["variant"], g, a, p.mutation_rate, w, LABELS,
                params={"noise": kind, "p": rate}, seed=seed, space=m["space"], descriptor=m["descriptor"],
                exit_rule=exit_rule)
            for r in check_replicates(replicates) for e in exits for m in models
            for kind, rate in conditions(rates, kinds)]


def _round(s, job, intended, model, coords, rng, rnd) -> dict:
    from ..udhm import Decision

    mask = intended(s.archive)
    if not mask.any() or mask.all():
        raise ValueError(f"replicate {job.replicate}, round {rnd}: the intended selection holds "
                         f"{int(mask.sum())} of {len(mask)} elites")
    noisy = mislabel(mask, float(job.param("p")), job.param("noise"), coords, rng)
    if not noisy.any() or noisy.all():  # the user must leave something on each side
        noisy = mask
    genomes = s.archive.data("dict", fields="solution")
    descriptors = s.elite_descriptors() if job.space == "behaviour" else None
    clean = Decision.fit(genomes, mask, variant="none", model=model, space=job.space,
                         descriptors=descriptors)  # what was meant, on the same map
    s.select(noisy, variant=job.variant, space=job.space, model=model)
    s.illuminate(job.generations_after, progress=False)
    row = {"label": f"round{rnd}", "round": rnd, "mislabelled": int((noisy != mask).sum()),
           "mislabelled_selected": int((noisy & ~mask).sum())}
    row.update(measure(s.archive, intended, [clean]))
    return row


def run_job(job: Job, state: dict, projection: dict) -> list[dict]:
    s = session(job, state)
    intended = ExitSelector(job.exit, 1)
    rng = np.random.default_rng([job.seed, job.replicate, job.exit, int(1e6 * float(job.param("p")))])
    model = projection_model(projection)
    rows = [_round(s, job, intended, model, model.training_coords, rng, 1)]
    model = s.projection_model(job.space)  # the continued archive's map, as the user sees it in round 2
    rows.append(_round(s, job, intended, model, model.training_coords, rng, 2))
    return rows


# -- summary and report ------------------------------------------------------


def summarize(df):
    """Per task, variant, noise kind, p and round: runs, medians [25 %,
    75 %] of correct/incorrect/drift against the intended selection."""
    import pandas as pd

    if not len(df):
        return pd.DataFrame()
    df = labelled_variants(df)
    rows = []
    for (task, v, kind, p, rnd), g in df.groupby(["task", "variant", "noise", "p", "round"], sort=True):
        row = {"task": task, "variant": v, "noise": kind, "p": float(p), "round": int(rnd), "runs": len(g),
               "mislabelled": float(np.median(g["mislabelled"]))}
        for m in ("correct", "incorrect", "drift"):
            row[m], row[f"{m} 25%"], row[f"{m} 75%"] = quantiles(g[m])
        rows.append(row)
    return pd.DataFrame(rows)


def repair(summary):
    """Per task, variant, kind and p: median correct and incorrect % after
    round 1 and round 2, and the change (pp); p = 0 is the reference."""
    import pandas as pd

    rows = []
    for (task, v, kind, p), g in summary.groupby(["task", "variant", "noise", "p"], sort=True):
        r = g.set_index("round")
        if 1 not in r.index or 2 not in r.index:
            continue
        rows.append({"task": task, "variant": v, "noise": kind, "p": p, "runs": int(r["runs"].min()),
                     "correct 1": r.loc[1, "correct"], "correct 2": r.loc[2, "correct"],
                     "incorrect 1": r.loc[1, "incorrect"], "incorrect 2": r.loc[2, "incorrect"],
                     "drift 1": r.loc[1, "drift"], "drift 2": r.loc[2, "drift"]})
    out = pd.DataFrame(rows)
    if not len(out):
        return out
    # The user who errs on nobody first, then each kind by its rate.
    out["_k"] = out["noise"].map({"none": 0, **{k: i + 1 for i, k in enumerate(KINDS)}})
    return out.sort_values(["task", "variant", "_k", "p"]).drop(columns="_k").reset_index(drop=True)


def figure(summary, tasks):
    """Per task and variant (a row of panels): correct % and incorrect %
    against p, per kind (colour) and round (solid round 1, dashed round
    2); p = 0 drawn in both kinds."""
    plt = report.pyplot()
    panels = [(task, v) for task in tasks for v in dict.fromkeys(summary[summary["task"] == task]["variant"])]
    fig, axes = plt.subplots(len(panels), 2, figsize=(11, 3.6 * len(panels) + 0.6), squeeze=False)
    colour = {"uniform": "#3b4cc0", "border": "#e08a00"}
    for i, (task, v) in enumerate(panels):
        t = summary[(summary["task"] == task) & (summary["variant"] == v)]
        zero = t[t["noise"] == "none"]
        for kind in KINDS:
            for rnd, ls in ((1, "-"), (2, "--")):
                g = pd_concat(zero[zero["round"] == rnd], t[(t["noise"] == kind) & (t["round"] == rnd)])
                if g.empty:
                    continue
                g = g.sort_values("p")
                for j, m in enumerate(("correct", "incorrect")):
                    axes[i, j].plot(100 * g["p"], g[m], ls, marker="o", color=colour[kind], lw=2,
                                    label=f"{kind}, round {rnd}")
        for j, m in enumerate(("correct", "incorrect")):
            ax = axes[i, j]
            ax.set_ylim(0, 100)
            ax.grid(True, alpha=0.3)
            ax.set_xlabel("elites mislabelled (%)")
            ax.set_ylabel(f"{m} % (intended selection)")
            ax.set_title(f"{report.TASK_TITLES[task]}, {v}: {m} %")
    report.figure_legend(fig, axes)
    fig.tight_layout(rect=(0, 0.7 / (3.6 * len(panels) + 0.6), 1, 1))
    return fig


def pd_concat(a, b):
    import pandas as pd

    return pd.concat([a, b], ignore_index=True)


def write_report(df, out) -> list[Path]:
    """``noisy-user.md`` and ``noisy-user.png``/``.svg``."""
    out = Path(out)
    tasks = report.tasks_of(df)
    s = summarize(df)
    rep = repair(s)
    proto = []
    for task, g in labelled_variants(df).groupby("task"):
        proto.append(f"- {report.TASK_TITLES[task]}: {g['replicate'].nunique()} replicates × ring-1 exits "
                     f"{sorted(g['exit'].unique().tolist())}, variants {sorted(g['variant'].unique().tolist())}, "
                     f"p {sorted(float(x) for x in g['p'].unique())} of kinds "
                     f"{sorted(k for k in g['noise'].unique() if k != 'none')}; first iteration "
                     f"{int(g['generations'].iloc[0])} generations, {int(g['generations_after'].iloc[0])} after each "
                     f"round, mutation {report.pct(g['mutation_rate'].iloc[0])}, w_p {g['penalty_weight'].iloc[0]:g}, "
                     f"seed {int(g['seed'].iloc[0])}, udqd {g['version'].iloc[0]}; {len(g)} rows, "
                     f"{g['seconds'].sum():.0f} s of run time")
    lines = ["| task | variant | mislabelled | p | runs | correct % round 1 → 2 | incorrect % round 1 → 2 | "
             "drift round 1 → 2 |", "|---|---|---|---|---|---|---|---|"]
    for _, r in rep.iterrows():
        kind = "nobody (p = 0)" if r["noise"] == "none" else r["noise"]
        lines.append(f"| {report.TASK_TITLES[r['task']]} | {r['variant']} | {kind} | {100 * r['p']:g} % | "
                     f"{r['runs']} | {report.num(r['correct 1'], 'correct')} → {report.num(r['correct 2'], 'correct')} | "
                     f"{report.num(r['incorrect 1'], 'incorrect')} → {report.num(r['incorrect 2'], 'incorrect')} | "
                     f"{report.num(r['drift 1'], 'drift')} → {report.num(r['drift 2'], 'drift')} |")
    detail = ["| task | variant | mislabelled | p | round | runs | elites mislabelled | correct % | incorrect % | "
              "drift |", "|---|---|---|---|---|---|---|---|---|---|"]
    for _, r in s.iterrows():
        detail.append(f"| {report.TASK_TITLES[r['task']]} | {r['variant']} | {r['noise']} | {100 * r['p']:g} % | "
                      f"{r['round']} | {r['runs']} | {r['mislabelled']:.0f} | " + " | ".join(
                          f"{report.num(r[m], m)} [{report.num(r[f'{m} 25%'], m)}, {report.num(r[f'{m} 75%'], m)}]"
                          for m in ("correct", "incorrect", "drift")) + " |")
    md = ["# A designer who errs", "", "\n".join(proto), report.blas_md(df), "",
          "The user means ring-1 exit e but mislabels p of the elites: uniformly drawn ones, or those nearest the "
          "selection's border on the similarity map. Round 1 selects the first iteration's archive; round 2 the "
          "archive after the continuation, with the same kind and rate of errors. Correct %, incorrect % against "
          "the intended selection; drift from a model of the intended selection on the same map. Medians over "
          "the runs.", "", "## Does a second round repair the first round's errors?", "", "\n".join(lines), "",
          "![noisy user](noisy-user.png)", "", "## Every measurement: medians [25 %, 75 %]", "", "\n".join(detail), ""]
    written = [atomic_write_text(out / "noisy-user.md", "\n".join(md))]
    written += report.save(figure(s, tasks), out, "noisy-user")
    return written


def _specs_of(args, task):
    from .options import common, penalty_weight, subset

    c = common(args)
    extra = dict(penalty_weight(args), **subset(args, exits="exits", variants="variants", rates="rates", kinds="kinds"))
    return specs(task, c.pop("replicates"), **c, **extra)


def _options(p):
    from .. import variants
    from .options import add_exits, add_penalty_weight, add_variants

    add_penalty_weight(p)
    add_exits(p)
    add_variants(p, variants.names(), "combined", behaviour=True)
    p.add_argument("--rates", nargs="+", type=float, default=None, metavar="P",
                   help="fractions of the elites mislabelled (default: 0 0.05 0.1 0.2 0.3; --quick: 0 0.2)")
    p.add_argument("--kinds", nargs="+", choices=KINDS, default=None,
                   help="which errors: uniform, border (default: both)")


EXPERIMENT = Experiment("noisy-user", "a user who mislabels 0-30 % of the elites (uniformly or at the border), and "
                        "a second round by the same user", specs=_specs_of, write=write_report, options=_options,
                        headline=True)
