"""The ``udqd`` command: ``udqd loop`` (the default), ``illuminate``, ``select``, ``demo``."""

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
    opts = {}  # unset options: the task's paper settings
    if args.batch_size is not None:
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
                                                   "heading_deg": getattr(args, "heading", None),
                                                   "batch_size": me.batch_size, "mutation_rate": me.mutation_rate,
                                                   "init": me.init, "n_init": me.n_init}, indent=2))
    written = [run, out / "run.json"] + write_archive_outputs(task, me.archive, out, "", f"{name}, {generations} generations")
    st = me.archive.stats
    print(f"archive: {st.num_elites} elites ({st.coverage:.1%} of {me.archive.cells} cells), "
          f"best objective {st.obj_min if me.archive.minimize else st.obj_max:.4g}, {me.evaluations} evaluations")
    for p in written:
        print(f"wrote {p}")
    return 0


def _fmt(m: dict) -> str:
    drift = "-" if m["drift"] != m["drift"] else f"{m['drift']:.3f}"
    return f"correct {m['correct']:.1f}%  incorrect {m['incorrect']:.1f}%  drift {drift}  ({m['elites']} elites)"


def select_and_continue(session, exit, variant, generations, penalty_weight, out: Path, progress=True) -> dict:
    """Simulated user selects ring-1 ``exit``; the session continues for
    ``generations``; writes the after pictures, the Fig. 6-7 figure, the drift
    map, metrics.json and the session. Returns the metrics."""
    import json

    plt = _agg()
    from . import plot
    from ._io import atomic_savefig, atomic_write_text
    from .archive import GridArchive
    from .metrics import selection_metrics
    from .users import ExitSelector

    task = session.task
    before = selection_metrics(session.archive, exit)
    before_archive = GridArchive.from_state(session.archive.state())
    before_coords = session.similarity_map()[["tsne_0", "tsne_1"]].to_numpy()
    mask = ExitSelector(exit)(session.archive)
    print(f"selecting exit {exit}: {int(mask.sum())} of {len(mask)} elites, variant {variant}")
    dec = session.select(mask, variant=variant, penalty_weight=penalty_weight)
    before["drift"] = selection_metrics(before_archive, exit, dec)["drift"]
    print(f"continuing for {generations} generations")
    session.illuminate(generations, progress=progress)
    after = selection_metrics(session.archive, exit, dec)
    sol = session.archive.data("dict", fields=["solution"])["solution"]
    after_coords = dec.predict(sol)
    written = write_archive_outputs(task, session.archive, out, "after_", f"after selecting exit {exit} ({variant})")
    fig = plot.selection_figure(task, [("before", before_archive, before_coords), ("after", session.archive, after_coords)], exit)
    written.append(atomic_savefig(fig, out / "selection.png", dpi=110))
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(5.5, 5))
    plot.similarity_map(after_coords, dec.drift(sol), ax=ax, label="drift", vmin=0, vmax=1,
                        title="after: similarity map (T̂) coloured by drift")
    written.append(atomic_savefig(fig, out / "drift_map.png", dpi=120, bbox_inches="tight"))
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(5.5, 5))
    plot.archive(session.archive, dec.drift(sol), ax=ax, title="after: drift per niche")
    written.append(atomic_savefig(fig, out / "after_archive_drift.png", dpi=120, bbox_inches="tight"))
    plt.close(fig)
    metrics = {"exit": exit, "variant": variant, "penalty_weight": dec.penalty_weight,
               "generations_after": generations, "before": before, "after": after}
    # NaN (no drift without a model) is not JSON: write null.
    clean = json.loads(json.dumps(metrics), parse_constant=lambda c: None)
    written.append(atomic_write_text(out / "metrics.json", json.dumps(clean, indent=2)))
    written.append(session.save(out / "session"))
    print(f"before: {_fmt(before)}")
    print(f"after:  {_fmt(after)}")
    for p in written:
        print(f"wrote {p}")
    return metrics


def _select(args) -> int:
    import json

    from . import presets
    from .map_elites import MapElites
    from .session import DesignSession

    run = Path(args.run)
    meta_path = run / "run.json"
    if not meta_path.exists():
        raise FileNotFoundError(f"{run} holds no illuminate run (missing run.json); run `udqd illuminate --out {run}` first")
    meta = json.loads(meta_path.read_text())
    name = presets.check_name(meta["task"])
    task = presets.make_task(name, **({"heading_deg": meta["heading_deg"]} if name == "control" else {}))
    me = MapElites.load(run / "run.npz", task)
    session = DesignSession.from_map_elites(me)
    gens = args.generations if args.generations is not None else presets.PAPER[name]["generations_after"]
    w = args.penalty_weight if args.penalty_weight is not None else session.penalty_weight
    out = Path(args.out) if args.out else run / f"select-exit{args.exit}-{args.variant}"
    select_and_continue(session, args.exit, args.variant, gens, w, out, progress=not args.quiet)
    return 0


def _loop(args) -> int:
    from . import presets
    from .session import DesignSession

    name = presets.check_name(args.task)
    p = presets.PAPER[name]
    task = presets.make_task(name, **({"heading_deg": args.heading} if name == "control" else {}))
    session = DesignSession(task, seed=args.seed)  # the task's paper settings and w_p
    gens = args.generations if args.generations is not None else p["generations"]
    after = args.generations_after if args.generations_after is not None else p["generations_after"]
    out = Path(args.out)
    print(f"{name}: first iteration, {gens} generations, seed {args.seed}")
    session.illuminate(gens, progress=not args.quiet)
    for path in write_archive_outputs(task, session.archive, out, "before_", f"{name}, first iteration"):
        print(f"wrote {path}")
    select_and_continue(session, args.exit, args.variant, after, session.penalty_weight, out, progress=not args.quiet)
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="udqd",
        description="User driven quality diversity.",
        epilog="With no command (or only options), udqd runs `udqd loop`: the paper's whole loop "
        "on the path-planning task, writing to udqd-out/.",
    )
    sub = p.add_subparsers(dest="command")

    demo = sub.add_parser("demo", help="draw random valid paths in the multimodal maze")
    demo.add_argument("--out", default="udqd-out", help="output folder (default: udqd-out)")
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--paths", type=int, default=200, help="number of random valid paths to draw")
    demo.set_defaults(func=_demo)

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
    ill.set_defaults(func=_illuminate)

    sel = sub.add_parser("select", help="continue an illuminate run after a simulated user's selection")
    sel.add_argument("--run", required=True, help="folder written by `udqd illuminate`")
    sel.add_argument("--exit", type=int, choices=[1, 2, 3], required=True, help="ring-1 exit the user selects")
    sel.add_argument("--variant", choices=["none", "udhm", "seeding", "combined"], default="combined")
    sel.add_argument("--generations", type=int, default=None, help="generations after selection (default 4096)")
    sel.add_argument("--penalty-weight", type=float, default=None, help="w_p (default: 10 planning, 200 control)")
    sel.add_argument("--out", default=None, help="output folder (default: RUN/select-exitE-VARIANT)")
    sel.add_argument("--quiet", action="store_true")
    sel.set_defaults(func=_select)

    loop = sub.add_parser("loop", help="the whole loop: illuminate, select an exit, continue (the default job)")
    loop.add_argument("--task", choices=["planning", "control"], default="planning")
    loop.add_argument("--exit", type=int, choices=[1, 2, 3], default=1)
    loop.add_argument("--variant", choices=["none", "udhm", "seeding", "combined"], default="combined")
    loop.add_argument("--generations", type=int, default=None, help="first iteration (default: paper's)")
    loop.add_argument("--generations-after", type=int, default=None, help="after selection (default 4096)")
    loop.add_argument("--seed", type=int, default=0)
    loop.add_argument("--heading", type=float, default=30.0, help="robot start heading in degrees (control)")
    loop.add_argument("--out", default="udqd-out", help="output folder (default: udqd-out)")
    loop.add_argument("--quiet", action="store_true")
    loop.set_defaults(func=_loop)

    from .experiments.cli import add_parser as add_experiments

    add_experiments(sub)  # `udqd experiment ...` and the `udqd table1` alias

    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0].startswith("-") and argv[0] not in ("-h", "--help")):
        argv = ["loop", *argv]  # plain `udqd [options]` runs the whole loop
    args = p.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, RuntimeError) as exc:
        print(f"udqd: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
