"""``udqd experiment table1|penalty-sweep|mutation-sweep|behaviour`` and the
``udqd table1`` alias."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

EXPERIMENTS = {
    "table1": "the paper's Table 1: 4 mutation distances x 6 replicates x 3 exits x 4 variants",
    "penalty-sweep": "the penalty-weight sweep (Fig. 8): UDHM at w_p 0..500, 6 replicates",
    "mutation-sweep": "the mutation-distance sweep (Fig. 9) with KS tests combined vs seeding",
    "behaviour": "beyond the paper: genome vs behaviour model x weighted vs weight-free penalty, without and "
                 "with the gate, and the weight-free drift-first and calibrated rules (combined), "
                 "4 mutation distances x 6 replicates x 3 exits",
}


def _options(p: argparse.ArgumentParser, *, table1=False, behaviour=False, weighted=False):
    if weighted:
        p.add_argument("--penalty-weight", type=float, default=None, metavar="W",
                       help="w_p of the penalised variants (default: the task's paper weight, 10 planning, "
                       "200 control; part of each run's settings)")
    if table1:
        p.add_argument("--distances", choices=["paper", "single"], default="paper",
                       help="paper: the four mutation distances Table 1 averages over; single: only the one "
                       "the paper's text states (1 %% control, 5 %% planning), a quarter of the runs")
    if behaviour:
        p.add_argument("--distances", nargs="+", default=["paper"], metavar="RATE",
                       help="mutation distances of the continuation: paper (Table 1's four per task, the "
                       "default), single (the one the paper's text states: 1 %% control, 5 %% planning) or "
                       "fractions of the gene range (0.01 = 1 %%)")
        p.add_argument("--descriptor", choices=["arc", "multiscale"], default="arc",
                       help="the behaviour model's descriptor: arc (the path at 32 equal steps of arc length, "
                       "the default) or multiscale (where the path has led after 32 geometric arc lengths, "
                       "2 to 2000 units; part of each behaviour run's settings)")
        from .behaviour import VARIANTS

        p.add_argument("--variants", nargs="+", choices=VARIANTS, default=None, metavar="VARIANT",
                       help="which combined variants to compare (default: all of " + ", ".join(VARIANTS) + ")")
        p.add_argument("--spaces", nargs="+", choices=["genome", "behaviour"], default=None, metavar="SPACE",
                       help="which model spaces: genome, behaviour (default: both)")
    p.add_argument("--task", choices=["planning", "control", "both", "airfoil"], default="both",
                   help="which task (default: both of the paper's; airfoil: the design case, selected by nose "
                   "radius, NeuralFoil)")
    p.add_argument("--replicates", type=int, default=None, help="replicates per setting (default 6; --quick: 1)")
    p.add_argument("--out", default="udqd-out/experiments",
                   help="output folder; experiments in one folder share runs (default: udqd-out/experiments)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing Dask scheduler (tcp://host:port); default: a local cluster")
    p.add_argument("--workers", type=int, default=None,
                   help="local cluster: worker processes (default: one per core)")
    p.add_argument("--native-blas", action="store_true",
                   help="local cluster: let OpenBLAS pick this CPU's own kernels (default: its AVX2 'Haswell' "
                   "ones on every x86-64 CPU that has them, so that the selection model's numbers agree between "
                   "machines; OPENBLAS_CORETYPE, when set, wins)")
    p.add_argument("--quick", action="store_true",
                   help="a first look in minutes: 1 replicate, short budgets (1024+256 planning, 128+64 control)")
    p.add_argument("--generations", type=int, default=None, help="first iteration (default: the paper's)")
    p.add_argument("--generations-after", type=int, default=None, help="continuation (default: 4096)")
    p.add_argument("--children", type=int, default=None, metavar="N",
                   help="children per generation in both iterations (default: the paper's 32; the authors' "
                   "code makes 30; part of each run's settings)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--authors-exit-rule", action="store_true",
                   help="also measure correct/incorrect with the authors' first-goal exit rule (evalFirstGoal.m)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def add_parser(subparsers):
    """Register ``experiment`` (with its three experiments) and the
    ``table1`` alias on an argparse subparsers object."""
    exp = subparsers.add_parser("experiment", help="the paper's evaluation on Dask (resumable)",
                                description="Run one of the paper's experiments on Dask; finished runs are kept "
                                "in OUT/runs.parquet and skipped when the command is run again.")
    which = exp.add_subparsers(dest="experiment", required=True, metavar="{" + ",".join(EXPERIMENTS) + "}")
    for name, help in EXPERIMENTS.items():
        q = which.add_parser(name, help=help, description=help)
        _options(q, table1=name == "table1", behaviour=name == "behaviour", weighted=name != "penalty-sweep")
        q.set_defaults(func=main, experiment=name)
    t1 = subparsers.add_parser("table1", help="alias of `udqd experiment table1`",
                               description=EXPERIMENTS["table1"])
    _options(t1, table1=True, weighted=True)
    t1.set_defaults(func=main, experiment="table1")


def _specs(args) -> list:
    from . import behaviour, mutation_sweep, penalty_sweep, table1
    from .runs import with_children

    if args.replicates is not None and args.replicates < 1:
        raise ValueError(f"--replicates must be 1 or more, got {args.replicates}")
    for opt in ("generations", "generations_after"):
        v = getattr(args, opt)
        if v is not None and v < 0:
            raise ValueError(f"--{opt.replace('_', '-')} must be 0 or more, got {v}")
    children = getattr(args, "children", None)
    if children is not None and children < 1:
        raise ValueError(f"--children must be 1 or more, got {children}")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be 1 or more, got {args.workers}")
    if args.workers is not None and args.scheduler is not None:
        raise ValueError("--workers sizes a local cluster; it cannot be used with --scheduler")
    if args.native_blas and args.scheduler is not None:
        raise ValueError("--native-blas sets a local cluster's kernels; a scheduler's workers keep their own")
    w = getattr(args, "penalty_weight", None)
    if w is not None and not (np.isfinite(w) and w >= 0):
        raise ValueError(f"--penalty-weight must be a finite number >= 0, got {w}")
    reps = args.replicates if args.replicates is not None else (1 if args.quick else 6)
    tasks = ["planning", "control"] if args.task == "both" else [args.task]
    module = {"table1": table1, "penalty-sweep": penalty_sweep, "mutation-sweep": mutation_sweep,
              "behaviour": behaviour}[args.experiment]
    rule = "crossing+first-goal" if args.authors_exit_rule else "crossing"
    rates = _rates(getattr(args, "distances", "paper"))
    out = []
    for t in tasks:
        extra = {} if w is None else {"penalty_weight": w}
        if rates == "single":
            extra["distances"] = (table1.SINGLE_DISTANCE[t],)
        elif rates != "paper":
            extra["distances"] = rates
        if getattr(args, "descriptor", "arc") != "arc":
            extra["descriptor"] = args.descriptor
        if args.experiment == "behaviour" and (args.variants or args.spaces):
            extra["combinations"] = behaviour.choose(args.variants, args.spaces)
        out += module.specs(t, reps, quick=args.quick, generations=args.generations,
                            generations_after=args.generations_after, seed=args.seed, exit_rule=rule, **extra)
    return with_children(out, children)


def _rates(distances):
    """``--distances``: "paper", "single", or (behaviour) mutation distances
    as fractions of the gene range."""
    if isinstance(distances, str):
        return distances
    if distances in (["paper"], ["single"]):
        return distances[0]
    try:
        rates = tuple(float(d) for d in distances)
    except ValueError:
        raise ValueError(f"--distances takes paper, single or fractions of the gene range, got {distances}") from None
    if any(not (0 < r < 1) for r in rates):
        raise ValueError(f"--distances must be fractions of the gene range in (0, 1), got {list(rates)}")
    return rates


def main(args) -> int:
    """Run the experiment of parsed ``args``: check everything, run the
    missing runs, write the report."""
    from . import report
    from .runner import close, connect, run_specs
    from .store import RunStore

    specs = _specs(args)
    out = Path(args.out)
    store = RunStore(out)  # an --out that is a file fails here, before any work
    writer = {"table1": report.write_table1, "penalty-sweep": report.write_penalty_sweep,
              "mutation-sweep": report.write_mutation_sweep, "behaviour": report.write_behaviour}[args.experiment]
    # An unreachable scheduler is an error before anything is written; a
    # local cluster is only started when runs are missing.
    client = connect(args.scheduler, quiet=args.quiet) if args.scheduler else None
    try:
        with store:
            missing = {s.key for s in specs} - store.done_keys()
            print(f"{args.experiment}: {len(specs)} runs, {len(specs) - len(missing)} already in {store.path}")
            if missing:
                client = client or connect(None, args.workers, quiet=args.quiet, native_blas=args.native_blas)
                t0 = time.perf_counter()
                n = run_specs(specs, store, client, progress=not args.quiet, desc=args.experiment)
                print(f"ran {n} runs in {time.perf_counter() - t0:.0f} s")
            df = store.rows([s.key for s in specs])
            written = writer(df, out)
    finally:
        if client is not None:
            close(client)
    for p in [store.path] + written:
        print(f"wrote {p}")
    md = next(p for p in written if p.suffix == ".md")
    if not args.quiet:
        print(md.read_text().split("\n## ")[1] if args.experiment in ("table1", "behaviour") else "", end="")
    return 0

