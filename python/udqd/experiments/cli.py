"""``udqd experiment NAME`` for every experiment of
:mod:`udqd.experiments.registry`, and the ``udqd table1`` alias."""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def _options(p: argparse.ArgumentParser, experiment) -> None:
    """The options every experiment takes, and ``experiment``'s own."""
    from ..task_options import add_task

    experiment.options(p)
    add_task(p, choices=["planning", "control", "both", "airfoil"], default="both",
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


def setup(exp):
    """``udqd experiment``'s subcommands, one per experiment (the command
    is registered by :mod:`udqd.cli`)."""
    from .registry import experiments

    found = experiments()
    which = exp.add_subparsers(dest="experiment", required=True, metavar="{" + ",".join(found) + "}")
    for name, e in found.items():
        q = which.add_parser(name, help=e.help.replace("%", "%%"), description=e.help)  # argparse %-formats help
        _options(q, e)
        q.set_defaults(func=main, experiment=name)


def setup_table1(t1):
    """The options of ``udqd table1``, the alias of ``udqd experiment table1``."""
    from .registry import get

    _options(t1, get("table1"))
    t1.set_defaults(experiment="table1")


def add_parser(subparsers):
    """``experiment`` and the ``table1`` alias on an argparse subparsers
    object, as :func:`udqd.cli.build_parser` has them."""
    setup(subparsers.add_parser("experiment"))
    setup_table1(subparsers.add_parser("table1"))
    subparsers.choices["table1"].set_defaults(func=main)


def _check(args) -> None:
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


def _specs(args) -> list:
    """The runs of the parsed options' experiment, every task's."""
    from .registry import get
    from .runs import with_children

    _check(args)
    experiment = get(args.experiment)
    tasks = ["planning", "control"] if args.task == "both" else [args.task]
    out = []
    for t in tasks:
        out += experiment.specs(args, t)
    return with_children(out, getattr(args, "children", None))


def main(args) -> int:
    """Run the experiment of parsed ``args``: check everything, run the
    missing runs, write the report."""
    from .registry import get
    from .runner import close, connect, run
    from .store import RunStore

    specs = _specs(args)
    experiment = get(args.experiment)
    out = Path(args.out)
    store = RunStore(out)  # an --out that is a file fails here, before any work
    keys = [k for s in specs for k in s.row_keys]
    # An unreachable scheduler is an error before anything is written; a
    # local cluster is only started when runs are missing.
    client = connect(args.scheduler, quiet=args.quiet) if args.scheduler else None
    try:
        with store:
            missing = set(keys) - store.done_keys()
            print(f"{args.experiment}: {len(keys)} runs, {len(set(keys)) - len(missing)} already in {store.path}")
            if missing:
                client = client or connect(None, args.workers, quiet=args.quiet, native_blas=args.native_blas)
                t0 = time.perf_counter()
                n = run(specs, store, client, progress=not args.quiet, desc=args.experiment)
                print(f"ran {n} runs in {time.perf_counter() - t0:.0f} s")
            df = store.rows(keys)
            written = experiment.write(df, out)
    finally:
        if client is not None:
            close(client)
    for p in [store.path] + written:
        print(f"wrote {p}")
    md = next(p for p in written if p.suffix == ".md")
    if not args.quiet and experiment.headline:
        print(md.read_text().split("\n## ")[1], end="")
    return 0
