"""The ``udqd`` command: ``udqd illuminate``, ``udqd select``, ``udqd demo``."""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

import numpy as np


def _agg():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _demo(args) -> int:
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
    ax.set_title(f"{len(x)} random valid paths, coloured by ring-1 exit")
    out = Path(args.out) / "maze.png"
    atomic_savefig(fig, out, dpi=120, bbox_inches="tight")
    plt.close(fig)
    print(f"wrote {out}")
    return 0


def write_archive_outputs(task, archive, out: Path, prefix: str, title: str) -> list[Path]:
    """The archive as CSV and the three pictures: objective, ring-1 exit,
    every 5th elite's path on the maze."""
    plt = _agg()
    from . import plot
    from ._io import atomic_savefig, atomic_write_text

    written = []
    buf = io.StringIO()
    archive.data("pandas").to_csv(buf, index=False)
    written.append(atomic_write_text(out / f"{prefix}archive.csv", buf.getvalue()))
    fig, ax = plt.subplots(figsize=(5.5, 5))
    plot.archive(archive, "objective", ax=ax, title=f"{title}: objective")
    written.append(atomic_savefig(fig, out / f"{prefix}archive_objective.png", dpi=120, bbox_inches="tight"))
    plt.close(fig)
    if "exits" in archive.extra_fields:
        fig, ax = plt.subplots(figsize=(5.5, 5))
        plot.archive(archive, "exit", ax=ax, title=f"{title}: ring-1 exit")
        written.append(atomic_savefig(fig, out / f"{prefix}archive_exits.png", dpi=120, bbox_inches="tight"))
        plt.close(fig)
    if hasattr(task, "maze") and hasattr(task, "trajectories"):
        fig, ax = plt.subplots(figsize=(6, 6))
        plot.maze(task.maze, plot.elite_paths(task, archive, every=5), ax=ax)
        ax.set_title(f"{title}: every 5th elite")
        written.append(atomic_savefig(fig, out / f"{prefix}paths.png", dpi=120, bbox_inches="tight"))
        plt.close(fig)
    return written


def _illuminate(args) -> int:
    import json

    from . import presets
    from ._io import atomic_write_text
    from .map_elites import MapElites

    name = presets.check_name(args.task)
    opts = presets.map_elites_options(name)
    if args.batch_size:
        opts["batch_size"] = args.batch_size
    if args.mutation_rate is not None:
        opts["mutation_rate"] = args.mutation_rate
    generations = args.generations if args.generations is not None else presets.PAPER[name]["generations"]
    task = presets.make_task(name, **({"heading_deg": args.heading} if name == "control" else {}))
    out = Path(args.out)
    me = MapElites(task, seed=args.seed, **opts)
    print(f"illuminating {name}: {generations} generations x {me.batch_size} children, seed {args.seed}")
    me.run(generations, progress=not args.quiet)
    run = me.save(out / "run.npz")
    atomic_write_text(out / "run.json", json.dumps({"task": name, "seed": args.seed, "generations": generations,
                                                   "heading_deg": getattr(args, "heading", None), **opts}, indent=2))
    written = [run, out / "run.json"] + write_archive_outputs(task, me.archive, out, "", f"{name}, {generations} generations")
    st = me.archive.stats
    print(f"archive: {st.num_elites} elites ({st.coverage:.1%} of {me.archive.cells} cells), "
          f"best objective {st.obj_min if me.archive.minimize else st.obj_max:.4g}, {me.evaluations} evaluations")
    for p in written:
        print(f"wrote {p}")
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="udqd", description="User driven quality diversity.")
    sub = p.add_subparsers(dest="command")

    demo = sub.add_parser("demo", help="draw random valid paths in the multimodal maze")
    demo.add_argument("--out", default="udqd-out", help="output folder (default: udqd-out)")
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--paths", type=int, default=200, help="number of random valid paths to draw")
    demo.set_defaults(run=_demo)

    ill = sub.add_parser("illuminate", help="run MAP-Elites on a task and write the archive and pictures")
    ill.add_argument("--task", choices=["planning", "control"], default="planning")
    ill.add_argument("--generations", type=int, default=None,
                     help="generations (default: the paper's first iteration, 8192 planning / 2048 control)")
    ill.add_argument("--seed", type=int, default=0)
    ill.add_argument("--heading", type=float, default=30.0, help="robot start heading in degrees (control)")
    ill.add_argument("--batch-size", type=int, default=None)
    ill.add_argument("--mutation-rate", type=float, default=None)
    ill.add_argument("--out", default="udqd-out/illuminate", help="output folder")
    ill.add_argument("--quiet", action="store_true", help="no progress bar")
    ill.set_defaults(run=_illuminate)

    args = p.parse_args(argv)
    if args.command is None:
        args = p.parse_args(["illuminate", *(argv or [])])
    try:
        return args.run(args)
    except (ValueError, FileNotFoundError) as exc:
        print(f"udqd: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
