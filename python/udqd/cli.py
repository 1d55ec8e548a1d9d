"""The ``udqd`` command: ``udqd loop`` (the default), ``illuminate``,
``select``, ``demo``, ``ui``, ``experiment`` and ``table1``.

Subcommands are registered with :func:`register_command` (one call each, see
docs/design.md, "Where to extend"). Every argument is checked before any
work starts; outputs that exist are never overwritten without ``--force``;
Ctrl-C during an illumination or the continuation after a selection stops at
the end of the generation, saves a checkpoint and prints the command that
resumes it (``--resume``). The workflow itself is :mod:`udqd.workflow`, the
pictures :mod:`udqd.pictures`, the task options :mod:`udqd.task_options`.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from . import pictures, workflow
from .task_options import add_archive, add_task_options, finite, make_archive, saved_kwargs, task_kwargs
from .workflow import CHECKPOINT, EXIT_INTERRUPTED, read_mask, resume_continuation, select_and_continue

__all__ = ["EXIT_INTERRUPTED", "UsageError", "build_parser", "main", "register_command"]


class UsageError(ValueError):
    """An argument that cannot work (printed as one ``udqd: error:`` line)."""


@dataclass(frozen=True)
class Command:
    """A registered subcommand (see :func:`register_command`)."""

    name: str
    help: str
    description: str
    setup: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int] | None


_COMMANDS: dict[str, Command] = {}


def register_command(name: str, *, help: str, description: str, setup, run=None) -> None:
    """Add a subcommand: ``setup(parser)`` adds its arguments, ``run(args)``
    does the work and returns the exit status. A command with subcommands
    of its own (``udqd experiment``) adds them in ``setup``, each with its
    ``func``, and passes no ``run``."""
    if name in _COMMANDS:
        raise ValueError(f"the command {name!r} is registered already")
    _COMMANDS[name] = Command(name, help, description, setup, run)


# -- argument types (argparse reports a bad value before anything runs) -------


def _int_at_least(low: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if v < low:
            raise argparse.ArgumentTypeError(f"must be at least {low}, got {v}")
        return v

    parse.__name__ = f"int>={low}"
    return parse


def _float_at_least(low: float):
    def parse(text: str) -> float:
        v = finite(text)
        if v < low:
            raise argparse.ArgumentTypeError(f"must be a finite number >= {low}, got {text}")
        return v

    parse.__name__ = "number"
    return parse


_generations = _int_at_least(1)
_seed = _int_at_least(0)


# -- helpers -------------------------------------------------------------------


def _make_task(name: str, kwargs: dict):
    from .tasks import registry

    return registry.make(name, **kwargs)


def _out_dir(path, outputs, force: bool) -> Path:
    """The output folder, refusing a file and (without ``--force``) outputs
    that exist already."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} is a file, not a folder")
    there = [o for o in outputs if (out / o).exists()]
    if there and not force:
        raise UsageError(f"{out} holds earlier outputs ({', '.join(there)}); pass --force to overwrite them "
                         "or choose another --out")
    return out


def _has_exits(task) -> bool:
    return "exits" in (task.extra_fields or {})


def _selector(args, task):
    """The selection of ``select``/``loop``: ``--exit`` (maze tasks) or
    ``--selector MODULE:NAME`` (a callable archive -> mask, any task)."""
    from .tasks.registry import factory
    from .users import ExitSelector, as_selector

    exit_, sel = getattr(args, "exit", None), getattr(args, "selector", None)
    if exit_ is not None and sel is not None:
        raise UsageError("pass --exit or --selector, not both")
    if sel is not None:
        if ":" not in sel:
            raise UsageError(f"--selector must be MODULE:NAME, got {sel!r}")
        return as_selector(factory(sel))
    if not _has_exits(task):
        raise UsageError(f"the task {args.task!r} has no ring exits: pass --selector MODULE:NAME")
    return ExitSelector(1 if exit_ is None else exit_)


# -- demo ------------------------------------------------------------------------


def _setup_demo(p):
    p.add_argument("--out", default="udqd-out", help="output folder")
    p.add_argument("--seed", type=_seed, default=0, help="random seed")
    p.add_argument("--paths", type=_int_at_least(1), default=200, help="number of random valid paths to draw")
    p.add_argument("--force", action="store_true", help="overwrite an existing maze.png")


def _demo(args) -> int:
    out = _out_dir(args.out, ["maze.png"], args.force)
    print(f"wrote {pictures.write_random_paths(out / 'maze.png', args.paths, args.seed)}")
    return 0


# -- illuminate ------------------------------------------------------------------

def _setup_illuminate(p):
    add_task_options(p)
    p.add_argument("--generations", type=_generations, default=None,
                   help="generations (default: the task's first iteration, 8192 planning / 2048 control)")
    p.add_argument("--seed", type=_seed, default=0, help="random seed")
    p.add_argument("--batch-size", type=_int_at_least(1), default=None, help="children per generation "
                   "(default: the task's, 32)")
    p.add_argument("--mutation-rate", type=_float_at_least(0.0), default=None,
                   help="mutation sigma as a fraction of each gene's range (default: the task's)")
    add_archive(p)
    p.add_argument("--out", default="udqd-out/illuminate", help="output folder")
    p.add_argument("--resume", action="store_true",
                   help="continue the interrupted run in --out (its settings come from OUT/run.json)")
    p.add_argument("--force", action="store_true", help="overwrite the outputs of an earlier run in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="evaluate on the Dask cluster whose scheduler is at ADDRESS (tcp://host:8786), in a "
                   "steady state (udqd.DaskEvaluator; 'local': a LocalCluster of one worker per core)")
    p.add_argument("--deterministic", action="store_true",
                   help="with --scheduler: take results in submission order, so the seed fixes the run whatever "
                   "the timing (the default takes each as it arrives: faster)")


def _illuminate(args) -> int:
    if args.scheduler is None:
        if args.deterministic:
            raise UsageError("--deterministic needs --scheduler")
        return _illuminate_here(args, None)
    from .evaluation import DaskEvaluator
    from .experiments.runner import close, connect

    client = connect(None if args.scheduler == "local" else args.scheduler, quiet=args.quiet)
    try:
        return _illuminate_here(args, DaskEvaluator(client, deterministic=args.deterministic))
    finally:
        close(client)


def _illuminate_here(args, evaluator) -> int:
    if args.resume:
        task, meta = workflow.read_illumination(args.out, args.task)
        return workflow.run_illumination(task, meta, args.out, progress=not args.quiet, resume=True,
                                         evaluator=evaluator)
    out = _out_dir(args.out, workflow.RUN_OUTPUTS, args.force)
    kwargs = task_kwargs(args)
    task = _make_task(args.task, kwargs)
    generations = args.generations if args.generations is not None else task.settings.generations
    meta = {"task": args.task, "task_kwargs": saved_kwargs(task, kwargs), "seed": args.seed, "generations": generations,
            "heading_deg": kwargs.get("heading_deg")}
    opts = {k: v for k, v in (("batch_size", args.batch_size), ("mutation_rate", args.mutation_rate))
            if v is not None}  # unset options: the task's settings
    if args.archive != "grid":
        meta["archive"] = {"kind": args.archive, "cells": args.cells}
        opts["archive"] = make_archive(task, args.archive, cells=args.cells, seed=args.seed)
    return workflow.run_illumination(task, meta, out, progress=not args.quiet, options=opts, evaluator=evaluator)


# -- select ------------------------------------------------------------------------

def _add_selection_options(p, *, exit_default, mask=False):
    from . import variants
    from .udhm import SPACES

    how = p.add_mutually_exclusive_group()
    how.add_argument("--exit", type=int, choices=[1, 2, 3], default=exit_default,
                     help="the ring-1 exit the simulated user selects (maze tasks)")
    how.add_argument("--selector", default=None, metavar="MODULE:NAME",
                     help="your own selection: a callable archive -> bool mask (any task; instead of --exit)")
    if mask:
        how.add_argument("--mask", default=None, metavar="FILE",
                         help="a hand selection: a .npy bool array over the elites (archive.data() order) or a "
                         "CSV of cell indices (instead of --exit or --selector)")
    p.add_argument("--variant", default="combined", choices=list(variants.names()),
                   help="what the selection does: " + "; ".join(
                       f"{v}: {variants.get(v).description}" for v in variants.names()))
    p.add_argument("--penalty-weight", type=_float_at_least(0.0), default=None,
                   help="w_p of the drift penalty (default: the task's, 10 planning / 200 control)")
    p.add_argument("--space", choices=list(SPACES), default="genome",
                   help="what the selection model compares: the genomes (the paper) or what the solutions do "
                   "(the task's behaviour descriptor: planning's path resampled to 32 points, control's "
                   "multiscale descriptor, where the trajectory has led after 32 geometric arc lengths; "
                   "--task-arg descriptor=arc|multiscale chooses; tasks with a behaviour descriptor)")


def _check_space(space: str, task) -> str:
    from .tasks.base import descriptor_dim

    if space == "behaviour" and descriptor_dim(task) is None:
        raise UsageError(f"--space behaviour needs a task with a behaviour descriptor; "
                         f"{type(task).__name__} has none")
    return space


def _setup_select(p):
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--run", help="folder written by `udqd illuminate`")
    src.add_argument("--session", help="a saved design session (`udqd ui`, or an earlier round): continue it "
                     "for another round and save it back")
    p.add_argument("--task", default=None, metavar="MODULE:FACTORY",
                   help="the task of a run or session made with your own task (a saved file never names code "
                   "to run; built-in tasks need no --task)")
    _add_selection_options(p, exit_default=None, mask=True)
    p.add_argument("--generations", type=_generations, default=None,
                   help="generations after the selection (default: the task's, 4096)")
    p.add_argument("--out", default=None, help="output folder (default: RUN/select-<selection>-<variant>, "
                   "SESSION/round<N>-<selection>-<variant>)")
    p.add_argument("--resume", action="store_true",
                   help="finish the continuation that a Ctrl-C stopped (the same command plus --resume)")
    p.add_argument("--force", action="store_true", help="overwrite the outputs of an earlier select in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _resume_command(args) -> str:
    """The command line that resumes this one (``--resume`` added)."""
    import shlex

    argv = list(getattr(args, "command_line", None) or [args.command])
    return "udqd " + shlex.join(argv if "--resume" in argv else argv + ["--resume"])


def _select(args) -> int:
    from .map_elites import MapElites
    from .session import DesignSession

    if args.session is not None:  # a further round of a saved design session
        # a built-in task is rebuilt from the saved spec; the user's own only with --task
        session = DesignSession.load(args.session, args.task)
        task, base = session.task, Path(args.session)
        args.task = args.task or type(task).__name__
    else:
        base = Path(args.run)
        task, meta = workflow.read_run(base, args.task)
        args.task, session = meta["task"], None
    if args.mask is not None:  # argparse keeps --mask, --exit and --selector apart
        selector, tag = None, Path(args.mask).stem
    else:
        selector = _selector(args, task)
        tag = f"exit{selector.exit}" if hasattr(selector, "exit") else "selector"
    _check_space(args.space, task)
    name = f"select-{tag}-{args.variant}"
    if args.session is not None:
        name = f"round{session.iteration + 1}-{tag}-{args.variant}"
    out = Path(args.out or base / name)
    resume = _resume_command(args)
    if args.resume:
        if not (out / CHECKPOINT / "continue.json").exists():
            raise UsageError(f"{out} holds no interrupted select (needs {CHECKPOINT}/continue.json)")
        metrics = resume_continuation(out, selector, task, progress=not args.quiet, resume_command=resume)
        session = None if metrics is None else DesignSession.load(out / "session", task)
    else:
        out = _out_dir(out, workflow.SELECT_OUTPUTS, args.force)
        if session is None:
            session = DesignSession.from_map_elites(MapElites.load(base / "run.npz", task))
        if selector is None:
            selector = read_mask(args.mask, session.archive)
        gens = args.generations if args.generations is not None else task.settings.generations_after
        w = args.penalty_weight if args.penalty_weight is not None else session.penalty_weight
        metrics = select_and_continue(session, selector, args.variant, gens, w, out, progress=not args.quiet,
                                      resume_command=resume, space=args.space)
    if metrics is None:
        return EXIT_INTERRUPTED
    if args.session is not None:
        print(f"wrote {session.save(args.session)} (the session, ready for the next round)")
    return 0


# -- loop --------------------------------------------------------------------------

def _setup_loop(p):
    add_task_options(p)
    _add_selection_options(p, exit_default=None)
    p.add_argument("--generations", type=_generations, default=None,
                   help="generations of the first iteration (default: the task's, 8192 planning / 2048 control)")
    p.add_argument("--generations-after", type=_generations, default=None,
                   help="generations after the selection (default: the task's, 4096)")
    p.add_argument("--seed", type=_seed, default=0, help="random seed")
    p.add_argument("--out", default="udqd-out", help="output folder")
    p.add_argument("--resume", action="store_true", help="continue the interrupted loop in --out")
    p.add_argument("--force", action="store_true", help="overwrite the outputs of an earlier loop in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--sail", action="store_true",
                   help="surrogate-assisted illumination (docs/sail.md): each iteration spends --budget true "
                        "evaluations, the generations illuminate the prediction map")
    p.add_argument("--budget", type=_int_at_least(50), default=1000,
                   help="with --sail: true evaluations per iteration (default 1000)")


def _loop(args) -> int:
    if args.resume:
        task, meta = workflow.read_loop(args.out, args.task)
        saved_selector = meta.get("selector")
        if saved_selector is not None and args.selector != saved_selector:  # it names code: the user names it
            raise UsageError(f"the loop in {args.out} selected with {saved_selector}; pass --selector "
                             f"{saved_selector} to resume it (a saved file never names code to run)")
        args.task, args.exit = meta["task"], meta["exit"]
        return workflow.run_loop(task, meta, _selector(args, task), args.out, progress=not args.quiet, resume=True)
    out = _out_dir(args.out, workflow.LOOP_OUTPUTS, args.force)
    kwargs = task_kwargs(args)
    task = _make_task(args.task, kwargs)
    selector = _selector(args, task)
    st = task.settings
    meta = {"task": args.task, "task_kwargs": saved_kwargs(task, kwargs), "seed": args.seed, "exit": args.exit,
            "selector": args.selector, "variant": args.variant, "space": _check_space(args.space, task),
            "penalty_weight": args.penalty_weight,
            "generations": args.generations or st.generations,
            "generations_after": args.generations_after or st.generations_after}
    if args.sail:
        meta["sail_budget"] = args.budget
    return workflow.run_loop(task, meta, selector, out, progress=not args.quiet)


register_command("loop", help="the whole loop: illuminate, select, continue (the default job)",
                 description="Run the paper's loop on a task: a first MAP-Elites iteration, a (simulated) "
                 "user's selection, and a second iteration steered by it. Writes the archives before and "
                 "after, the pictures, metrics.json and the session. Ctrl-C saves a checkpoint to resume "
                 "with --resume.", setup=_setup_loop, run=_loop)
register_command("illuminate", help="run MAP-Elites on a task and write the archive and pictures",
                 description="Run MAP-Elites on a task. Writes run.npz (the resumable run), run.json, "
                 "archive.csv and pictures of the archive. Ctrl-C saves a checkpoint to resume with "
                 "--resume.", setup=_setup_illuminate, run=_illuminate)
register_command("select", help="continue an illuminate run after a (simulated) user's selection",
                 description="Load a `udqd illuminate` run, select elites (a ring-1 exit for the maze tasks, "
                 "or your own selector), act on the selection with a variant and continue MAP-Elites. "
                 "Writes the after pictures, selection.png, metrics.json and the session. Ctrl-C saves a "
                 "checkpoint to resume with --resume.",
                 setup=_setup_select, run=_select)
register_command("demo", help="draw random valid paths in the multimodal maze",
                 description="Draw random valid paths of the path-planning task in the multimodal maze, "
                 "coloured by where they leave the inner ring (maze.png).", setup=_setup_demo, run=_demo)


def _lazy(module: str, name: str):
    """``module.name`` called on first use, so ``udqd loop`` imports neither
    the web app nor the experiments."""
    def call(x):
        import importlib

        return getattr(importlib.import_module(module, __package__), name)(x)

    return call


register_command("ui", help="select by hand in the browser: a local server over a design session",
                 description="Start a local web app over a design session: the similarity map, the archive "
                 "grid and the maze, selection by lasso, box or click, illumination with live progress, "
                 "decisions and their history. The session is saved after every decision and illumination.",
                 setup=_lazy(".ui.cli", "setup"), run=_lazy(".ui.cli", "run"))
register_command("experiment", help="the paper's evaluation on Dask (resumable)",
                 description="Run one of the paper's experiments on Dask; finished runs are kept in "
                 "OUT/runs.parquet and skipped when the command is run again.",
                 setup=_lazy(".experiments.cli", "setup"))
register_command("table1", help="alias of `udqd experiment table1`",
                 description="the paper's Table 1: 4 mutation distances x 6 replicates x 3 exits x 4 variants",
                 setup=_lazy(".experiments.cli", "setup_table1"), run=_lazy(".experiments.cli", "main"))


class _Help(argparse.ArgumentDefaultsHelpFormatter):
    """Shows each option's default, unless its help says it already or there is none."""

    def _get_help_string(self, action):
        h = action.help or ""
        if "default" in h or action.default in (None, [], False, argparse.SUPPRESS):
            return h
        return super()._get_help_string(action)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``udqd`` parser with every registered command; given ``command``,
    only that one gets its arguments (the others' modules, e.g. the
    experiments', are then not imported)."""
    from . import __version__

    fmt = _Help
    p = argparse.ArgumentParser(
        prog="udqd", formatter_class=fmt,
        description="User driven quality diversity: MAP-Elites with a model of the designer's selection.",
        epilog="With no command (or only options), udqd runs `udqd loop`: the paper's whole loop "
        "on the path-planning task, writing to udqd-out/.",
    )
    p.add_argument("--version", action="version", version=f"udqd {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for c in _COMMANDS.values():
        sp = sub.add_parser(c.name, help=c.help, description=c.description, formatter_class=fmt)
        if command is not None and c.name != command:
            continue
        c.setup(sp)
        if c.run is not None:
            sp.set_defaults(func=c.run)
    return p


def main(argv=None) -> int:
    """Run ``udqd`` with ``argv`` (default: the process's arguments); returns
    the exit status (0, 2 for an error, 130 after a Ctrl-C)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0].startswith("-") and argv[0] not in ("-h", "--help", "--version")):
        argv = ["loop", *argv]  # plain `udqd [options]` runs the whole loop
    args = build_parser(argv[0] if argv[0] in _COMMANDS else None).parse_args(argv)
    args.command_line = argv  # for the resume command printed after a Ctrl-C
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("\nudqd: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (ValueError, TypeError, FileNotFoundError, RuntimeError, OSError) as exc:
        print(f"udqd: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())