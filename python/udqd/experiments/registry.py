"""The experiments, by name: each module owns its runs, summary and report
and describes itself as one :class:`Experiment`; this is the one list of
them that ``udqd experiment NAME`` reads.

A new experiment is a module of this package with an ``EXPERIMENT`` and
its name in :data:`MODULES`.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from importlib import import_module
from pathlib import Path
from typing import Callable

#: The experiment modules, in the order ``udqd experiment --help`` lists them.
MODULES = ("table1", "penalty_sweep", "mutation_sweep", "behaviour", "decisions", "retraction", "noisy_user",
           "pareto")


def _no_options(parser: argparse.ArgumentParser) -> None:
    return None


@dataclass(frozen=True)
class Experiment:
    """One experiment of the command line.

    Attributes:
        name: the subcommand (``udqd experiment NAME``).
        help: one line for the help texts.
        specs: ``specs(args, task) -> list`` — one task's runs from the parsed
            options (:class:`~udqd.experiments.runs.RunSpec` or
            :class:`~udqd.experiments.jobs.Job`).
        write: ``write(rows, out) -> list[Path]`` — the Markdown report and
            figures from the store's rows of these runs.
        options: adds the experiment's own options to its parser.
        headline: print the report's first section after a run.
    """

    name: str
    help: str
    specs: Callable[[argparse.Namespace, str], list]
    write: Callable[..., list[Path]]
    options: Callable[[argparse.ArgumentParser], None] = _no_options
    headline: bool = False


def experiments() -> dict[str, Experiment]:
    """Every experiment by name, in :data:`MODULES`' order."""
    out = {}
    for m in MODULES:
        exp = import_module(f"{__package__}.{m}").EXPERIMENT
        out[exp.name] = exp
    return out


def get(name: str) -> Experiment:
    """The experiment called ``name``; ValueError names the known ones."""
    found = experiments()
    if name not in found:
        raise ValueError(f"experiment must be one of {tuple(found)}, got {name!r}")
    return found[name]
