"""Command-line options that several experiments take, and the settings
every experiment reads from the parsed options (:func:`common`)."""

from __future__ import annotations

import argparse

import numpy as np


def add_penalty_weight(p: argparse.ArgumentParser) -> None:
    p.add_argument("--penalty-weight", type=float, default=None, metavar="W",
                   help="w_p of the penalised variants (default: the task's paper weight, 10 planning, "
                   "200 control; part of each run's settings)")


def penalty_weight(args) -> dict:
    """``{"penalty_weight": w}`` when ``--penalty-weight`` was given (checked), else ``{}``."""
    w = getattr(args, "penalty_weight", None)
    if w is None:
        return {}
    if not (np.isfinite(w) and w >= 0):
        raise ValueError(f"--penalty-weight must be a finite number >= 0, got {w}")
    return {"penalty_weight": w}


def common(args) -> dict:
    """The settings every experiment's ``specs`` takes from the options:
    replicates (6, or 1 with ``--quick``), the budgets, the seed and the
    exit rule."""
    reps = args.replicates if args.replicates is not None else (1 if args.quick else 6)
    return dict(replicates=reps, quick=args.quick, generations=args.generations,
                generations_after=args.generations_after, seed=args.seed,
                exit_rule="crossing+first-goal" if getattr(args, "authors_exit_rule", False) else "crossing")


def with_common(fn):
    """``specs(args, task)`` from a module's ``specs(task, replicates, **settings)``."""
    def specs(args, task):
        c = common(args)
        return fn(task, c.pop("replicates"), **c)

    return specs


def add_exits(p: argparse.ArgumentParser) -> None:
    p.add_argument("--exits", nargs="+", type=int, default=None, metavar="E",
                   help="the ring-1 exits the simulated user selects (default: 1 2 3; --quick: 1)")


def add_variants(p: argparse.ArgumentParser, choices, default_text: str, behaviour: bool = False) -> None:
    """``--variants`` among ``choices``; ``behaviour``: each also on the
    behaviour model, as ``"NAME (behaviour model)"``."""
    from .jobs import variant_label

    names = list(choices)
    also = [variant_label("behaviour", v) for v in names] if behaviour else []
    tail = "; each also on the behaviour model as 'NAME (behaviour model)'" if behaviour else ""
    p.add_argument("--variants", nargs="+", choices=names + also, default=None, metavar="VARIANT",
                   help=f"which variants (default: {default_text}; one of {', '.join(names)}{tail})")


def subset(args, **names) -> dict:
    """The given ``--exits`` / ``--variants`` / ... as ``specs`` keywords
    (``names``: option → keyword); options left out keep the defaults."""
    out = {}
    for opt, kw in names.items():
        v = getattr(args, opt, None)
        if v is not None:
            if opt == "exits" and any(int(e) < 1 for e in v):
                raise ValueError(f"--exits must be 1 or more, got {v}")
            out[kw] = tuple(v)
    return out
