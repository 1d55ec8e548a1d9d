"""The ``udqd`` command."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def _demo(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
    ax.set_title(f"{len(x)} random valid paths, coloured by ring-1 exit")
    out = Path(args.out) / "maze.png"
    atomic_savefig(fig, out, dpi=120, bbox_inches="tight")
    print(f"wrote {out}")
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="udqd", description="User driven quality diversity.")
    sub = p.add_subparsers(dest="command")
    demo = sub.add_parser("demo", help="draw random valid paths in the multimodal maze")
    demo.add_argument("--out", default="udqd-out", help="output folder (default: udqd-out)")
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--paths", type=int, default=200, help="number of random valid paths to draw")
    demo.set_defaults(run=_demo)
    args = p.parse_args(argv)
    if args.command is None:
        args = p.parse_args(["demo", *(argv or [])])
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
