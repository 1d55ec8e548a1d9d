"""The picture files udqd's commands write: an archive as CSV with its
pictures, the before/after pictures of a selection, random maze paths.

Each picture is drawn by :mod:`udqd.plot` and saved atomically (a file is
whole or absent); each function returns the paths it wrote.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np


def pyplot():
    """matplotlib's pyplot on the Agg backend (files only, no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path, **kw) -> Path:
    from ._io import atomic_savefig

    written = atomic_savefig(fig, path, **kw)
    pyplot().close(fig)
    return written


def objective_limits(*archives) -> tuple:
    """(min, max) of the raw objective over the archives: shared colour limits."""
    vals = [a.data("dict", fields="raw_objective" if "raw_objective" in a.extra_fields else "objective")
            for a in archives if len(a)]
    vals = np.concatenate(vals) if vals else np.zeros(0)
    return (float(vals.min()), float(vals.max())) if len(vals) else (None, None)


def write_archive_outputs(task, archive, out: Path, prefix: str, title: str, limits=(None, None)) -> list[Path]:
    """The archive as CSV and its pictures: objective (2 measures; colour
    limits ``limits``), ring-1 exit (maze tasks), every 5th elite's path
    (tasks with trajectories)."""
    plt = pyplot()
    from . import plot
    from ._io import atomic_write_text

    written = []
    buf = io.StringIO()
    archive.data("pandas").to_csv(buf, index=False)
    written.append(atomic_write_text(out / f"{prefix}archive.csv", buf.getvalue()))
    if archive.measure_dim != 2 or not len(archive):
        return written
    fig, ax = plt.subplots(figsize=(5.5, 5))
    plot.archive(archive, "objective", ax=ax, title=f"{title}: objective of each cell's elite",
                 vmin=limits[0], vmax=limits[1])
    written.append(_save(fig, out / f"{prefix}archive_objective.png", dpi=120, bbox_inches="tight"))
    if "exits" in archive.extra_fields:
        fig, ax = plt.subplots(figsize=(5.5, 5))
        plot.archive(archive, "exit", ax=ax, title=f"{title}: where each elite leaves the inner ring")
        written.append(_save(fig, out / f"{prefix}archive_exits.png", dpi=120, bbox_inches="tight"))
    if hasattr(task, "trajectories"):
        fig, ax = plt.subplots(figsize=(6, 6))
        p = plot.elite_paths(task, archive, every=5)
        if getattr(task, "maze", None) is not None:
            plot.maze(task.maze, p, ax=ax)
        else:
            plot.lines(p, ax=ax)
        ax.set_title(f"{title}: one elite in 5")
        written.append(_save(fig, out / f"{prefix}paths.png", dpi=120, bbox_inches="tight"))
    return written


def write_selection_pictures(task, selector, before, after, drift, out: Path) -> list[Path]:
    """The pictures of a finished continuation. ``before`` and ``after`` are
    ``(archive, similarity-map coordinates)``; ``drift`` is each after
    elite's drift from the selection. Writes the before objective map, the
    after archive's pictures, the Fig. 6-7 figure (``selection.png``), the
    drift map and the after archive coloured by drift."""
    plt = pyplot()
    from . import plot

    (before_archive, before_coords), (archive, after_coords) = before, after
    limits = objective_limits(before_archive, archive)  # before and after share their colour limits
    written = []
    if before_archive.measure_dim == 2:
        fig, ax = plt.subplots(figsize=(5.5, 5))
        plot.archive(before_archive, "objective", ax=ax, title="before selecting: objective of each cell's elite",
                     vmin=limits[0], vmax=limits[1])
        written.append(_save(fig, out / "before_archive_objective.png", dpi=120, bbox_inches="tight"))
    written += write_archive_outputs(task, archive, out, "after_", f"after selecting {selector.label}", limits)
    axes = plot.selection_figure(task, [("before", before_archive, before_coords),
                                        ("after", archive, after_coords)], selector)
    written.append(_save(axes[0, 0].figure, out / "selection.png", dpi=110))
    fig, ax = plt.subplots(figsize=(5.5, 5))
    plot.similarity_map(after_coords, drift, ax=ax, label="drift from the selection (0 = like it)", vmin=0, vmax=1,
                        cmap=plot.DRIFT_CMAP, title="after: the elites on the similarity map, by drift")
    written.append(_save(fig, out / "drift_map.png", dpi=120, bbox_inches="tight"))
    if archive.measure_dim == 2:
        fig, ax = plt.subplots(figsize=(5.5, 5))
        plot.archive(archive, drift, ax=ax, label="drift from the selection (0 = like it)",
                     cmap=plot.DRIFT_CMAP, vmin=0, vmax=1, title="after: drift of each cell's elite")
        written.append(_save(fig, out / "after_archive_drift.png", dpi=120, bbox_inches="tight"))
    return written


def write_random_paths(path: Path, n: int, seed: int = 0) -> Path:
    """``n`` random valid paths of the path-planning task in the multimodal
    maze, coloured by where they leave the inner ring."""
    plt = pyplot()
    from . import plot
    from .tasks import PathPlanning

    task = PathPlanning()
    rng = np.random.default_rng(seed)
    found = []
    while sum(len(f) for f in found) < n:
        x = np.clip(rng.normal(0, 20, (4 * n, task.solution_dim)), -200, 200)
        found.append(x[task.evaluate(x).valid])
    x = np.concatenate(found)[:n]
    fig, ax = plt.subplots(figsize=(6, 6))
    plot.maze(task.maze, task.paths(x), ax=ax)
    ax.set_title(f"{len(x)} random valid paths, coloured by where they leave the inner ring")
    return _save(fig, Path(path), dpi=120, bbox_inches="tight")
