"""Table 1 of the paper (docs/design.md §7): per task, 6 replicates × 3 selected
exits, each continued with the four variants (none, UDHM, seeding,
combined); correct %, incorrect % and drift on the final archive, medians
over the 18 runs.

Per replicate the first MAP-Elites iteration is run once (the selected exit
does not affect it); per exit the model (t-SNE + GPs) is fit once and shared
by the four variants, which all continue from the same archive and random
state. Robot replicates start at headings 30°, 90°, …, 330°. Results go to a
CSV row by row, so an interrupted run resumes where it stopped.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from .. import variants as _variants
from .._io import atomic_write_text
from ..map_elites import MapElites
from ..metrics import selection_metrics
from ..session import DesignSession
from ..tasks import registry
from ..udhm import Decision
from ..users import ExitSelector

#: The paper's Table 1 (medians over 18 runs), for comparison.
PAPER_TABLE1 = {
    ("planning", "correct"): {"none": 33, "udhm": 58, "seeding": 65, "combined": 72},
    ("planning", "incorrect"): {"none": 66, "udhm": 39, "seeding": 18, "combined": 7},
    ("planning", "drift"): {"none": None, "udhm": 0.01, "seeding": 0.17, "combined": 0.00},
    ("control", "correct"): {"none": 33, "udhm": 60, "seeding": 44, "combined": 60},
    ("control", "incorrect"): {"none": 66, "udhm": 39, "seeding": 52, "combined": 36},
    ("control", "drift"): {"none": None, "udhm": 0.03, "seeding": 0.48, "combined": 0.02},
}

COLUMNS = ["task", "replicate", "exit", "variant", "correct", "incorrect", "drift", "elites",
           "selected", "generations", "generations_after", "penalty_weight"]


def _task(name: str, replicate: int):
    if name == "control":
        return registry.make(name, heading_deg=30.0 + 60.0 * replicate)
    return registry.make(name)


def run_table1(task: str = "planning", *, replicates=6, exits=(1, 2, 3), variants=None,
               generations=None, generations_after=None, penalty_weight=None, out=None,
               progress=True, seed=0):
    """Run the protocol and return one row per run as a DataFrame.

    ``out``: a CSV path; rows already there (same task, replicate, exit,
    variant) are kept and not run again. Budgets default to the paper's.
    """
    import pandas as pd
    from tqdm.auto import tqdm

    if task not in ("planning", "control"):
        raise ValueError(f"Table 1 covers the paper's tasks 'planning' and 'control', got {task!r}")
    name = task
    p = registry.settings(name)
    gens = p.generations if generations is None else int(generations)
    after = p.generations_after if generations_after is None else int(generations_after)
    w = p.penalty_weight if penalty_weight is None else float(penalty_weight)
    variant_names = _variants.names() if variants is None else tuple(variants)
    for v in variant_names:
        _variants.get(v)  # ValueError naming the known variants
    reps = range(replicates) if isinstance(replicates, int) else list(replicates)
    done = pd.DataFrame(columns=COLUMNS)
    if out is not None and Path(out).exists():
        done = pd.read_csv(out)
    have = {(r.task, r.replicate, r.exit, r.variant) for r in done.itertuples()}
    rows = done.to_dict("records")
    todo = [(r, e, v) for r in reps for e in exits for v in variant_names if (name, r, e, v) not in have]
    bar = tqdm(total=len(todo), desc=f"Table 1 ({name})", unit="run", disable=not progress)
    for r in reps:
        if not any(t[0] == r for t in todo):
            continue
        t = _task(name, r)
        first = MapElites(t, seed=seed + r)  # the task's paper settings
        first.run(gens, progress=False)
        state = first.state()
        for e in exits:
            runs = [v for v in variant_names if (name, r, e, v) not in have]
            if not runs:
                continue
            base = DesignSession.from_map_elites(MapElites.from_state(state, t), penalty_weight=w)
            mask = ExitSelector(e)(base.archive)
            if not mask.any() or mask.all():
                for v in runs:  # nothing (or everything) to select: record, do not fit
                    rows.append(dict(task=name, replicate=r, exit=e, variant=v, correct=np.nan,
                                     incorrect=np.nan, drift=np.nan, elites=len(mask),
                                     selected=int(mask.sum()), generations=gens,
                                     generations_after=after, penalty_weight=w))
                    bar.update(1)
                continue
            fitted = base.select(mask, variant="none")
            for v in runs:
                s = DesignSession.from_map_elites(MapElites.from_state(state, t), penalty_weight=w)
                dec = Decision(model=fitted.model, coords=fitted.coords, genomes=fitted.genomes,
                               selected=fitted.selected, variant=v, penalty_weight=w, iteration=1)
                s.apply(dec)
                s.illuminate(after, progress=False)
                m = selection_metrics(s.archive, e, dec)
                rows.append(dict(task=name, replicate=r, exit=e, variant=v, correct=m["correct"],
                                 incorrect=m["incorrect"], drift=m["drift"], elites=m["elites"],
                                 selected=int(mask.sum()), generations=gens,
                                 generations_after=after, penalty_weight=w))
                bar.update(1)
                if out is not None:
                    buf = io.StringIO()
                    pd.DataFrame(rows, columns=COLUMNS).to_csv(buf, index=False)
                    atomic_write_text(out, buf.getvalue())
    bar.close()
    return pd.DataFrame(rows, columns=COLUMNS)


def summarize(df):
    """Medians per task and variant beside the paper's Table 1 (a DataFrame
    with rows (task, metric) and columns ``<variant>`` and ``<variant> (paper)``)."""
    import pandas as pd

    out = []
    for (task, metric), paper in PAPER_TABLE1.items():
        sub = df[df["task"] == task]
        if sub.empty:
            continue
        row = {"task": task, "metric": metric, "runs": int(sub.groupby("variant").size().max())}
        for v in list(dict.fromkeys([*_variants.names(), *sub["variant"].unique()])):
            vals = sub.loc[sub["variant"] == v, metric].dropna()
            row[v] = float(np.median(vals)) if len(vals) else np.nan
            row[f"{v} (paper)"] = paper.get(v)
        out.append(row)
    return pd.DataFrame(out).set_index(["task", "metric"])
