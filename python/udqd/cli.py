"""The ``udqd`` command: ``udqd loop`` (the default), ``illuminate``,
``select``, ``demo``, ``experiment`` and ``table1``.

Subcommands are registered with :func:`register_command` (one call each, see
docs/design.md, "Where to extend"). Every argument is checked before any
work starts; outputs that exist are never overwritten without ``--force``;
Ctrl-C during an illumination or the continuation after a selection stops at
the end of the generation, saves a checkpoint and prints the command that
resumes it (``--resume``).
"""

from __future__ import annotations

import argparse
import io
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

EXIT_INTERRUPTED = 130


class UsageError(ValueError):
    """An argument that cannot work (printed as one ``udqd: error:`` line)."""


@dataclass(frozen=True)
class Command:
    name: str
    help: str
    description: str
    setup: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


_COMMANDS: dict[str, Command] = {}
_PARSER_HOOKS: list = []


def register_command(name: str, *, help: str, description: str, setup, run) -> None:
    """Add a subcommand: ``setup(parser)`` adds its arguments, ``run(args)``
    does the work and returns the exit status."""
    if name in _COMMANDS:
        raise ValueError(f"the command {name!r} is registered already")
    _COMMANDS[name] = Command(name, help, description, setup, run)


def register_parser(add_parser) -> None:
    """Add subcommands by a function ``add_parser(subparsers)`` that calls
    ``subparsers.add_parser(...)`` itself and sets ``func`` (for packages
    that build their own parsers, e.g. ``udqd ui``)."""
    if add_parser not in _PARSER_HOOKS:
        _PARSER_HOOKS.append(add_parser)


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


def _float_at_least(low: float, *, strict=False):
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not np.isfinite(v) or v < low or (strict and v == low):
            raise argparse.ArgumentTypeError(f"must be a finite number {'>' if strict else '>='} {low}, got {text}")
        return v

    parse.__name__ = "number"
    return parse


def _finite(text: str) -> float:
    return _float_at_least(-np.inf)(text)


_finite.__name__ = "number"
_generations = _int_at_least(1)
_seed = _int_at_least(0)


def _task_arg(text: str):
    key, eq, value = text.partition("=")
    if not eq or not key.isidentifier():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value  # a plain string


_task_arg.__name__ = "KEY=VALUE"


# -- helpers -------------------------------------------------------------------


def _agg():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _add_task_options(p: argparse.ArgumentParser, *, heading=True) -> None:
    from .tasks import registry

    p.add_argument("--task", default=None, metavar="NAME|MODULE:FACTORY",
                   help=f"the task: one of {', '.join(registry.names())}, or MODULE:FACTORY for your own "
                   "(default: planning; with --resume, the saved run's built-in task; a run of your own task "
                   "resumes only with its --task again, since a saved file never names code to run)")
    if heading:
        p.add_argument("--heading", type=_finite, default=None,
                       help="robot start heading in degrees (control task only; default 30)")
    p.add_argument("--task-arg", type=_task_arg, action="append", default=[], metavar="KEY=VALUE",
                   help="a keyword argument for the task (VALUE as JSON, else a string); repeatable")


def _task_kwargs(args) -> dict:
    if args.task is None:
        args.task = "planning"
    kwargs = dict(getattr(args, "task_arg", []) or [])
    heading = getattr(args, "heading", None)
    if heading is not None:
        if args.task != "control":
            raise UsageError(f"--heading applies to the control task only, not to {args.task!r}")
        kwargs["heading_deg"] = heading
    return kwargs


def _make_task(name: str, kwargs: dict):
    from .tasks import registry

    return registry.make(name, **kwargs)


def _saved_task(meta: dict, args, where: str):
    """The task a saved ``run.json`` / ``loop.json`` names: a built-in one from
    its plain settings, the user's own only when ``--task`` names it again."""
    from .tasks import registry

    kwargs = meta.get("task_kwargs")
    if kwargs is None and meta.get("heading_deg") is not None:
        kwargs = {"heading_deg": meta["heading_deg"]}
    return registry.make_saved(meta.get("task"), kwargs, given=getattr(args, "task", None), where=where)


def _task_flag(name: str) -> str:
    """`` --task NAME`` where a resume needs it (the user's own task), else ''."""
    return f" --task {name}" if isinstance(name, str) and ":" in name else ""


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


class _StopOnCtrlC:
    """While active, Ctrl-C (SIGINT) asks the run to stop after the
    generation in progress instead of raising in the middle of it, so the
    saved checkpoint is a generation boundary and costs nothing until then.
    A second Ctrl-C raises ``KeyboardInterrupt`` at once (nothing saved)."""

    def __init__(self):
        self.asked = False
        self._old = None

    def _handler(self, signum, frame):
        if self.asked:
            raise KeyboardInterrupt
        self.asked = True
        print("\nstopping after this generation to save a checkpoint (Ctrl-C again to quit without saving)",
              file=sys.stderr)

    def __enter__(self):
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():  # signal handlers live in the main thread
            self._old = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc):
        import signal

        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        return False


def run_interruptible(me, generations: int, *, progress: bool, on_interrupt) -> bool:
    """Run ``me`` (a MapElites) for ``generations``. A Ctrl-C stops it after
    the generation in progress: ``on_interrupt(me)`` is called (to save a
    checkpoint) and False returned; True when all generations ran. A run
    resumed from that checkpoint equals an uninterrupted one."""
    target = me.generation + int(generations)
    with _StopOnCtrlC() as ctrl_c:
        me.run(generations, progress=progress, callback=lambda m: not ctrl_c.asked)
    if me.generation < target:
        on_interrupt(me)
        return False
    return True


def _interrupted(what: str, path: Path, resume: str) -> int:
    print(f"\ninterrupted: {what}; saved {path}", file=sys.stderr)
    print(f"resume with: {resume}", file=sys.stderr)
    return EXIT_INTERRUPTED


def _objective_limits(*archives) -> tuple:
    """(min, max) of the raw objective over the archives: shared colour limits."""
    vals = [a.data("dict", fields="raw_objective" if "raw_objective" in a.extra_fields else "objective")
            for a in archives if len(a)]
    vals = np.concatenate(vals) if vals else np.zeros(0)
    return (float(vals.min()), float(vals.max())) if len(vals) else (None, None)


def write_archive_outputs(task, archive, out: Path, prefix: str, title: str, limits=(None, None)) -> list[Path]:
    """The archive as CSV and its pictures: objective (2 measures; colour
    limits ``limits``), ring-1 exit (maze tasks), every 5th elite's path
    (tasks with trajectories)."""
    plt = _agg()
    from . import plot
    from ._io import atomic_savefig, atomic_write_text

    written = []
    buf = io.StringIO()
    archive.data("pandas").to_csv(buf, index=False)
    written.append(atomic_write_text(out / f"{prefix}archive.csv", buf.getvalue()))
    if archive.measure_dim != 2 or not len(archive):
        return written
    fig, ax = plt.subplots(figsize=(5.5, 5))
    plot.archive(archive, "objective", ax=ax, title=f"{title}: objective of each cell's elite",
                 vmin=limits[0], vmax=limits[1])
    written.append(atomic_savefig(fig, out / f"{prefix}archive_objective.png", dpi=120, bbox_inches="tight"))
    plt.close(fig)
    if "exits" in archive.extra_fields:
        fig, ax = plt.subplots(figsize=(5.5, 5))
        plot.archive(archive, "exit", ax=ax, title=f"{title}: where each elite leaves the inner ring")
        written.append(atomic_savefig(fig, out / f"{prefix}archive_exits.png", dpi=120, bbox_inches="tight"))
        plt.close(fig)
    if hasattr(task, "trajectories"):
        fig, ax = plt.subplots(figsize=(6, 6))
        p = plot.elite_paths(task, archive, every=5)
        if getattr(task, "maze", None) is not None:
            plot.maze(task.maze, p, ax=ax)
        else:
            plot.lines(p, ax=ax)
        ax.set_title(f"{title}: one elite in 5")
        written.append(atomic_savefig(fig, out / f"{prefix}paths.png", dpi=120, bbox_inches="tight"))
        plt.close(fig)
    return written


# -- demo ------------------------------------------------------------------------


def _setup_demo(p):
    p.add_argument("--out", default="udqd-out", help="output folder")
    p.add_argument("--seed", type=_seed, default=0, help="random seed")
    p.add_argument("--paths", type=_int_at_least(1), default=200, help="number of random valid paths to draw")
    p.add_argument("--force", action="store_true", help="overwrite an existing maze.png")


def _demo(args) -> int:
    out = _out_dir(args.out, ["maze.png"], args.force)
    plt = _agg()
    from . import plot
    from ._io import atomic_savefig
    from .tasks import PathPlanning

    task = PathPlanning()
    rng = np.random.default_rng(args.seed)
    found = []
    while sum(len(f) for f in found) < args.paths:
        x = np.clip(rng.normal(0, 20, (4 * args.paths, task.solution_dim)), -200, 200)
        found.append(x[task.evaluate(x).valid])
    x = np.concatenate(found)[: args.paths]
    fig, ax = plt.subplots(figsize=(6, 6))
    plot.maze(task.maze, task.paths(x), ax=ax)
    ax.set_title(f"{len(x)} random valid paths, coloured by where they leave the inner ring")
    path = atomic_savefig(fig, out / "maze.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    print(f"wrote {path}")
    return 0


# -- illuminate ------------------------------------------------------------------

_RUN_OUTPUTS = ["run.npz", "run.json", "archive.csv"]


def _setup_illuminate(p):
    _add_task_options(p)
    p.add_argument("--generations", type=_generations, default=None,
                   help="generations (default: the task's first iteration, 8192 planning / 2048 control)")
    p.add_argument("--seed", type=_seed, default=0, help="random seed")
    p.add_argument("--batch-size", type=_int_at_least(1), default=None, help="children per generation "
                   "(default: the task's, 32)")
    p.add_argument("--mutation-rate", type=_float_at_least(0.0), default=None,
                   help="mutation sigma as a fraction of each gene's range (default: the task's)")
    p.add_argument("--out", default="udqd-out/illuminate", help="output folder")
    p.add_argument("--resume", action="store_true",
                   help="continue the interrupted run in --out (its settings come from OUT/run.json)")
    p.add_argument("--force", action="store_true", help="overwrite the outputs of an earlier run in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _illuminate(args) -> int:
    from ._io import atomic_write_text
    from .map_elites import MapElites

    if args.resume:
        out = Path(args.out)
        meta_path, ckpt = out / "run.json", out / "checkpoint.npz"
        if not meta_path.exists() or not ckpt.exists():
            raise UsageError(f"{out} holds no interrupted run (needs run.json and checkpoint.npz)")
        meta = json.loads(meta_path.read_text())
        task = _saved_task(meta, args, f"the run in {out}")
        me = MapElites.load(ckpt, task)
        generations = int(meta["generations"])
        print(f"resuming {meta['task']} at generation {me.generation} of {generations}")
    else:
        out = _out_dir(args.out, _RUN_OUTPUTS, args.force)
        kwargs = _task_kwargs(args)
        task = _make_task(args.task, kwargs)
        opts = {k: v for k, v in (("batch_size", args.batch_size), ("mutation_rate", args.mutation_rate))
                if v is not None}  # unset options: the task's settings
        generations = args.generations if args.generations is not None else task.settings.generations
        me = MapElites(task, seed=args.seed, **opts)
        meta = {"task": args.task, "task_kwargs": kwargs, "seed": args.seed, "generations": generations,
                "heading_deg": kwargs.get("heading_deg"), "batch_size": me.batch_size,
                "mutation_rate": me.mutation_rate, "init": me.init, "n_init": me.n_init}
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "run.json", json.dumps(meta, indent=2))
        print(f"illuminating {args.task}: {generations} generations x {me.batch_size} children, seed {args.seed}")
    left = generations - me.generation
    ok = run_interruptible(me, max(left, 0), progress=not args.quiet,
                           on_interrupt=lambda m: m.save(out / "checkpoint.npz"))
    if not ok:
        return _interrupted(f"generation {me.generation} of {generations}", out / "checkpoint.npz",
                            f"udqd illuminate --resume --out {out}{_task_flag(meta['task'])}")
    run = me.save(out / "run.npz")
    (out / "checkpoint.npz").unlink(missing_ok=True)
    written = [run, out / "run.json"] + write_archive_outputs(task, me.archive, out, "",
                                                              f"{meta['task']}, {generations} generations")
    st = me.archive.stats
    print(f"archive: {st.num_elites} elites ({st.coverage:.1%} of {me.archive.cells} cells), "
          f"best objective {st.obj_min if me.archive.minimize else st.obj_max:.4g}, {me.evaluations} evaluations")
    for p in written:
        print(f"wrote {p}")
    return 0


# -- select ------------------------------------------------------------------------

_SELECT_OUTPUTS = ["metrics.json", "selection.png", "session", "checkpoint"]


def _fmt(m: dict) -> str:
    drift = "-" if m["drift"] != m["drift"] else f"{m['drift']:.3f}"
    return f"correct {m['correct']:.1f}%  incorrect {m['incorrect']:.1f}%  drift {drift}  ({m['elites']} elites)"


_CHECKPOINT = "checkpoint"  # OUT/checkpoint/: the session, the before archive and continue.json


def select_and_continue(session, selector, variant, generations, penalty_weight, out: Path, progress=True,
                        resume_command=None, space="genome") -> dict | None:
    """Select the elites that match ``selector`` (a selector or, for the maze
    tasks, an exit number); the session continues for ``generations``;
    writes the after pictures, the Fig. 6-7 figure, the drift map,
    metrics.json and the session. Returns the metrics. ``space``: the
    selection model describes the genomes or the behaviour descriptors.

    A Ctrl-C during the continuation saves ``OUT/checkpoint`` (resumed by
    :func:`resume_continuation`), prints ``resume_command`` and returns None."""
    from .archives import from_state
    from .metrics import selection_metrics
    from .users import LikeSelection, Mask, as_selector

    selector = as_selector(selector)
    before_archive = from_state(session.archive.state())
    before_coords = session.similarity_map(space)[["tsne_0", "tsne_1"]].to_numpy()
    mask = selector(session.archive)
    print(f"selecting {selector.label}: {int(mask.sum())} of {len(mask)} elites, variant {variant}, "
          f"model on the {space}")
    dec = session.select(mask, variant=variant, penalty_weight=penalty_weight, space=space)
    if isinstance(selector, Mask):  # a fixed mask fits one archive: measure by the decision's model
        selector = LikeSelection(dec, selector.label)
    before = selection_metrics(before_archive, selector, dec)
    plan = {"generations": int(generations), "target": session.map_elites.generation + int(generations),
            "variant": variant, "before": before}
    return _continue(session, selector, plan, before_archive, before_coords, out, progress, resume_command)


def resume_continuation(out: Path, selector, task, progress=True, resume_command=None) -> dict | None:
    """Finish a continuation that a Ctrl-C stopped (``OUT/checkpoint``).
    ``selector`` is the one of the first call; a hand mask is replaced by
    the decision's model, as there."""
    from ._io import load_npz
    from .archives import from_state
    from .session import DesignSession
    from .users import LikeSelection, Mask

    ckpt = Path(out) / _CHECKPOINT
    plan = json.loads((ckpt / "continue.json").read_text())
    session = DesignSession.load(ckpt, task)
    before = load_npz(ckpt / "before.npz", "before-selection archive")
    before_archive = from_state({k[len("archive__"):]: v for k, v in before.items() if k.startswith("archive__")})
    if selector is None or isinstance(selector, Mask):
        selector = LikeSelection(session.decisions[-1], plan.get("selection", "hand selection"))
    print(f"resuming the continuation at generation {session.map_elites.generation} of {plan['target']}")
    return _continue(session, selector, plan, before_archive, before["coords"], Path(out), progress, resume_command)


def _continue(session, selector, plan, before_archive, before_coords, out, progress, resume_command):
    from ._io import atomic_savez, atomic_write_text

    me = session.map_elites
    ckpt = out / _CHECKPOINT

    def save(_):
        session.save(ckpt)
        atomic_savez(ckpt / "before.npz", coords=before_coords,
                     **{f"archive__{k}": v for k, v in before_archive.state().items()})
        atomic_write_text(ckpt / "continue.json", json.dumps(dict(plan, selection=selector.label), indent=2))

    print(f"continuing for {plan['target'] - me.generation} generations")
    if not run_interruptible(me, plan["target"] - me.generation, progress=progress, on_interrupt=save):
        _interrupted(f"the continuation at generation {me.generation} of {plan['target']}", ckpt,
                     resume_command or "the same command with --resume")
        return None
    session.iteration += 1  # the similarity map's cache is keyed by the generation: no reset needed
    metrics = _write_after(session, selector, plan, before_archive, before_coords, out)
    if ckpt.exists():
        import shutil

        shutil.rmtree(ckpt)
    return metrics


def _write_after(session, selector, plan, before_archive, before_coords, out: Path) -> dict:
    """The outputs of a finished continuation: pictures, metrics.json, the session."""
    plt = _agg()
    from . import plot
    from ._io import atomic_savefig, atomic_write_text
    from .metrics import selection_metrics
    from .udhm import archive_drift
    from .users import ExitSelector

    task, dec, before = session.task, session.decisions[-1], plan["before"]
    after = selection_metrics(session.archive, selector, dec)
    if dec.space == "behaviour":
        after_coords = dec.predict(session.elite_descriptors())
    else:
        after_coords = dec.predict(session.archive.data("dict", fields="solution"))
    # before and after maps share their colour limits
    limits = _objective_limits(before_archive, session.archive)
    written = []
    if before_archive.measure_dim == 2:
        fig, ax = plt.subplots(figsize=(5.5, 5))
        plot.archive(before_archive, "objective", ax=ax, title="before selecting: objective of each cell's elite",
                     vmin=limits[0], vmax=limits[1])
        written.append(atomic_savefig(fig, out / "before_archive_objective.png", dpi=120, bbox_inches="tight"))
        plt.close(fig)
    written += write_archive_outputs(task, session.archive, out, "after_", f"after selecting {selector.label}",
                                     limits)
    axes = plot.selection_figure(task, [("before", before_archive, before_coords),
                                        ("after", session.archive, after_coords)], selector)
    fig = axes[0, 0].figure
    written.append(atomic_savefig(fig, out / "selection.png", dpi=110))
    plt.close(fig)
    drift = archive_drift(dec, session.archive)
    fig, ax = plt.subplots(figsize=(5.5, 5))
    plot.similarity_map(after_coords, drift, ax=ax, label="drift from the selection (0 = like it)", vmin=0, vmax=1,
                        cmap=plot.DRIFT_CMAP, title="after: the elites on the similarity map, by drift")
    written.append(atomic_savefig(fig, out / "drift_map.png", dpi=120, bbox_inches="tight"))
    plt.close(fig)
    if session.archive.measure_dim == 2:
        fig, ax = plt.subplots(figsize=(5.5, 5))
        plot.archive(session.archive, drift, ax=ax, label="drift from the selection (0 = like it)",
                     cmap=plot.DRIFT_CMAP, vmin=0, vmax=1, title="after: drift of each cell's elite")
        written.append(atomic_savefig(fig, out / "after_archive_drift.png", dpi=120, bbox_inches="tight"))
        plt.close(fig)
    metrics = {"selection": selector.label, "variant": plan["variant"], "space": dec.space,
               "penalty_weight": dec.penalty_weight, "generations_after": plan["generations"],
               "before": before, "after": after}
    if isinstance(selector, ExitSelector):
        metrics["exit"] = selector.exit
    # NaN (no drift without a model) is not JSON: write null.
    clean = json.loads(json.dumps(metrics), parse_constant=lambda c: None)
    written.append(atomic_write_text(out / "metrics.json", json.dumps(clean, indent=2)))
    written.append(session.save(out / "session"))
    print(f"before: {_fmt(before)}")
    print(f"after:  {_fmt(after)}")
    for p in written:
        print(f"wrote {p}")
    return metrics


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
                   "(the path or trajectory resampled to 32 points, or with --task-arg descriptor=multiscale "
                   "where it has led after 32 geometric arc lengths; tasks with a behaviour descriptor)")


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


def read_mask(path, archive):
    """A hand selection from a file as a :class:`~udqd.users.Mask`: a
    ``.npy`` bool (or 0/1) array with one entry per elite in
    ``archive.data()`` order, or a CSV with one column of cell indices
    (optional header ``index`` or ``cell``)."""
    from .users import Mask, check_mask

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no selection file {path}")
    cells = archive.data("dict", fields="index")
    if path.suffix == ".npy":
        try:
            raw = np.load(path, allow_pickle=False)
        except ValueError as exc:
            raise ValueError(f"{path}: not a plain .npy array ({exc})") from None
        return Mask(check_mask(raw, len(cells), f"{path}: the mask"), path.stem)
    import pandas as pd

    # Read as text: a cell index is a whole number; 18.7 is not cell 18, and
    # a number beyond int64 is an error, not an overflow.
    try:
        col = pd.read_csv(path, header=None, dtype=str, keep_default_na=False).iloc[:, 0].str.strip()
    except (ValueError, pd.errors.ParserError) as exc:
        raise ValueError(f"{path}: expected one column of cell indices ({exc})") from None
    if len(col) and col.iloc[0] in ("index", "cell"):
        col = col.iloc[1:]
    bad = [v for v in col if not (v.isdigit() and len(v) <= 18)]
    if bad:
        raise ValueError(f"{path}: expected one column of cell indices (whole numbers >= 0), got {bad[0]!r}")
    chosen = col.astype(np.int64).to_numpy()
    unknown = np.setdiff1d(chosen, cells)
    if len(unknown):
        raise ValueError(f"{path}: {len(unknown)} cell(s) hold no elite, e.g. {unknown[:5].tolist()}")
    return Mask(np.isin(cells, chosen), path.stem)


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
        meta_path = base / "run.json"
        if not meta_path.exists() or not (base / "run.npz").exists():
            raise FileNotFoundError(f"{base} holds no finished illuminate run (missing run.json or run.npz); "
                                    f"run `udqd illuminate --out {base}` first")
        meta = json.loads(meta_path.read_text())
        task = _saved_task(meta, args, f"the run in {base}")
        args.task = meta["task"]
        session = None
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
        if not (out / _CHECKPOINT / "continue.json").exists():
            raise UsageError(f"{out} holds no interrupted select (needs {_CHECKPOINT}/continue.json)")
        metrics = resume_continuation(out, selector, task, progress=not args.quiet, resume_command=resume)
        session = None if metrics is None else DesignSession.load(out / "session", task)
    else:
        out = _out_dir(out, _SELECT_OUTPUTS, args.force)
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

_LOOP_OUTPUTS = ["loop.json", "before_archive.csv", "metrics.json", "session"]


def _setup_loop(p):
    _add_task_options(p)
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


def _loop_resume_command(out: Path, meta: dict) -> str:
    """The command that resumes an interrupted loop: the user's own task and
    selector are named again, since loop.json never names code to run."""
    return f"udqd loop --resume --out {out}{_task_flag(meta['task'])}" + (
        f" --selector {meta['selector']}" if meta.get("selector") else "")


def _loop(args) -> int:
    from ._io import atomic_write_text
    from .session import DesignSession

    out = Path(args.out)
    ckpt = out / _CHECKPOINT
    if args.resume:
        if not (out / "loop.json").exists() or not (ckpt / "session.npz").exists():
            raise UsageError(f"{out} holds no interrupted loop (needs loop.json and {_CHECKPOINT}/session.npz)")
        meta = json.loads((out / "loop.json").read_text())
        task = _saved_task(meta, args, f"the loop in {out}")
        saved_selector = meta.get("selector")
        if saved_selector is not None and args.selector != saved_selector:  # it names code: the user names it
            raise UsageError(f"the loop in {out} selected with {saved_selector}; pass --selector {saved_selector} "
                             "to resume it (a saved file never names code to run)")
        args.task, args.exit = meta["task"], meta["exit"]
        selector = _selector(args, task)
        resume = _loop_resume_command(out, meta)
        if (ckpt / "continue.json").exists():  # stopped after the selection
            metrics = resume_continuation(out, selector, task, progress=not args.quiet, resume_command=resume)
            return 0 if metrics is not None else EXIT_INTERRUPTED
        session = DesignSession.load(ckpt, task)
        print(f"resuming the first iteration at generation {session.map_elites.generation} of {meta['generations']}")
    else:
        out = _out_dir(out, _LOOP_OUTPUTS, args.force)
        kwargs = _task_kwargs(args)
        task = _make_task(args.task, kwargs)
        selector = _selector(args, task)
        st = task.settings
        meta = {"task": args.task, "task_kwargs": kwargs, "seed": args.seed, "exit": args.exit,
                "selector": args.selector, "variant": args.variant, "space": _check_space(args.space, task),
                "penalty_weight": args.penalty_weight,
                "generations": args.generations or st.generations,
                "generations_after": args.generations_after or st.generations_after}
        session = DesignSession(task, seed=args.seed)  # the task's settings and w_p
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "loop.json", json.dumps(meta, indent=2))
        print(f"{args.task}: first iteration, {meta['generations']} generations, seed {meta['seed']}")
    resume = _loop_resume_command(out, meta)
    me = session.map_elites
    ok = run_interruptible(me, meta["generations"] - me.generation, progress=not args.quiet,
                           on_interrupt=lambda m: session.save(ckpt))
    if not ok:
        return _interrupted(f"generation {me.generation} of {meta['generations']}", ckpt, resume)
    session.iteration = 1
    for path in write_archive_outputs(task, session.archive, out, "before_", f"{meta['task']}, first iteration"):
        print(f"wrote {path}")
    w = meta["penalty_weight"] if meta["penalty_weight"] is not None else session.penalty_weight
    metrics = select_and_continue(session, selector, meta["variant"], meta["generations_after"], w, out,
                                  progress=not args.quiet, resume_command=resume, space=meta.get("space", "genome"))
    return 0 if metrics is not None else EXIT_INTERRUPTED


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


def _register_experiments():
    from .experiments.cli import add_parser

    register_parser(add_parser)  # `udqd experiment ...` and the `udqd table1` alias


_register_experiments()


def _ui_parser(sub):
    from .ui.cli import add_parser  # `udqd ui`: the web app's own parser

    add_parser(sub)


register_parser(_ui_parser)


class _Help(argparse.ArgumentDefaultsHelpFormatter):
    """Shows each option's default, unless its help says it already or there is none."""

    def _get_help_string(self, action):
        h = action.help or ""
        if "default" in h or action.default in (None, [], False, argparse.SUPPRESS):
            return h
        return super()._get_help_string(action)


def build_parser() -> argparse.ArgumentParser:
    """The ``udqd`` parser with every registered command."""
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
        c.setup(sp)
        sp.set_defaults(func=c.run)
    for add_parser in _PARSER_HOOKS:
        add_parser(sub)
    return p


def main(argv=None) -> int:
    p = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0].startswith("-") and argv[0] not in ("-h", "--help", "--version")):
        argv = ["loop", *argv]  # plain `udqd [options]` runs the whole loop
    args = p.parse_args(argv)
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
