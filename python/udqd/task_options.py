"""The task options that udqd's command lines share: ``--task``,
``--heading``, ``--task-arg`` and ``--descriptor``.

``udqd illuminate|select|loop``, ``udqd ui`` and ``udqd experiment`` name
their task with these options, so each option reads and is checked the same
way everywhere; :func:`task_kwargs` turns the parsed options into the
keyword arguments of :func:`udqd.tasks.registry.make`.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

#: the behaviour descriptors of the planning and control tasks
DESCRIPTORS = ("arc", "multiscale")

DESCRIPTOR_HELP = ("behaviour descriptor of the planning and control tasks: arc (the path at 32 equal steps of "
                   "arc length; planning's default) or multiscale (where it has led after 32 geometric arc "
                   "lengths: which way a robot left the start counts as much as where it ended; control's "
                   "default)")


def task_arg(text: str) -> tuple:
    """``KEY=VALUE`` as ``(key, value)``: VALUE read as JSON, else a string."""
    key, eq, value = text.partition("=")
    if not eq or not key.isidentifier():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value  # a plain string


task_arg.__name__ = "KEY=VALUE"


def finite(text: str) -> float:
    """A finite number (argparse reports anything else before work starts)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not np.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return v


finite.__name__ = "number"


def add_task(p: argparse.ArgumentParser, *, default=None, choices=None, help=None) -> None:
    """``--task``: a registered task's name or ``MODULE:FACTORY``."""
    if help is None:
        from .tasks import registry

        help = (f"the task: one of {', '.join(registry.names())}, or MODULE:FACTORY for your own "
                "(default: planning; with --resume, the saved run's built-in task; a run of your own task "
                "resumes only with its --task again, since a saved file never names code to run)")
    p.add_argument("--task", default=default, choices=choices,
                   metavar=None if choices else "NAME|MODULE:FACTORY", help=help)


def add_heading(p: argparse.ArgumentParser, *, default=None) -> None:
    """``--heading``: the control task's start heading in degrees."""
    shown = 30 if default is None else default
    p.add_argument("--heading", type=finite, default=default,
                   help=f"robot start heading in degrees (control task only; default {shown:g})")


def add_task_args(p: argparse.ArgumentParser) -> None:
    """``--task-arg KEY=VALUE`` (repeatable): any keyword of the task."""
    p.add_argument("--task-arg", type=task_arg, action="append", default=[], metavar="KEY=VALUE",
                   help="a keyword argument for the task (VALUE as JSON, else a string); repeatable")


def add_descriptor(p: argparse.ArgumentParser, *, help=DESCRIPTOR_HELP) -> None:
    """``--descriptor``: arc or multiscale (planning and control; unset: the task's default)."""
    p.add_argument("--descriptor", choices=list(DESCRIPTORS), default=None, help=help)


def add_task_options(p: argparse.ArgumentParser, *, heading=True) -> None:
    """``--task``, ``--heading`` (unless ``heading=False``) and ``--task-arg``."""
    add_task(p)
    if heading:
        add_heading(p)
    add_task_args(p)


def task_kwargs(args) -> dict:
    """The task's keyword arguments from the parsed options (``--task``
    defaults to planning); a ``ValueError`` for an option the task lacks."""
    if args.task is None:
        args.task = "planning"
    kwargs = dict(getattr(args, "task_arg", []) or [])
    heading = getattr(args, "heading", None)
    if heading is not None:
        if args.task != "control":
            raise ValueError(f"--heading applies to the control task only, not to {args.task!r}")
        kwargs["heading_deg"] = heading
    descriptor = getattr(args, "descriptor", None)
    if descriptor is not None:
        if args.task not in ("planning", "control"):
            raise ValueError(f"--descriptor is an option of the planning and control tasks, not of {args.task!r}")
        kwargs["descriptor"] = descriptor
    return kwargs


def saved_kwargs(task, kwargs: dict) -> dict:
    """The keyword arguments to save for ``task`` made with ``kwargs``: with
    its behaviour descriptor named, so that a file keeps the descriptor it was
    made with whatever the task's default is later (a file without one was
    made with arc, the only default then)."""
    kind = getattr(task, "descriptor_kind", None)
    if kind is None or getattr(task, "factory", None) is not None:
        return dict(kwargs)
    return dict(kwargs, descriptor=kind)


#: the archive kinds a command line can build
ARCHIVES = ("grid", "cvt")


def add_archive(p: argparse.ArgumentParser) -> None:
    """``--archive grid|cvt`` and ``--cells N`` (the CVT archive's centroids)."""
    p.add_argument("--archive", choices=list(ARCHIVES), default="grid",
                   help="archive of a new run: grid (the task's grid, the default) or cvt (a centroidal "
                        "Voronoi tessellation of the measure space, --cells centroids)")
    p.add_argument("--cells", type=int, default=500,
                   help="centroids of a CVT archive (--archive cvt; default 500)")


def make_archive(task, kind: str = "grid", *, cells: int = 500, dims=None, seed: int = 0, extra_fields=None):
    """The archive ``--archive`` names for ``task``: its grid (``dims``, else
    the task's), or a CVT archive of ``cells`` centroids over its measure
    ranges (k-means of uniform samples, ``seed``), with the task's extras
    and ``extra_fields``."""
    from .archives import CVTArchive
    from .map_elites import default_archive

    if kind not in ARCHIVES:
        raise ValueError(f"archive must be one of {ARCHIVES}, got {kind!r}")
    grid = default_archive(task, dims, extra_fields=extra_fields)
    if kind == "grid":
        return grid
    if isinstance(cells, bool) or not isinstance(cells, (int, np.integer)) or cells < 2:
        raise ValueError(f"--cells must be a whole number of at least 2, got {cells!r}")
    return CVTArchive(task.solution_dim, centroids=int(cells), ranges=task.measure_ranges,
                      minimize=bool(task.minimize), extra_fields=grid.extra_fields,
                      qd_score_offset=task.settings.qd_score_offset, seed=seed)
