"""Pictures with matplotlib: the maze with paths, archives, similarity maps."""

from __future__ import annotations

import numpy as np

from .palette import EXIT_COLORS, SELECTION_COLORS, WALL_COLOR  # one colour per meaning, shared with the UI


def _axes(ax, figsize=(6, 6)):
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=figsize)
    return ax


def maze(maze, paths=None, color_by="exit", ax=None, *, linewidth=0.8, alpha=0.7, number_exits=True):
    """Draw a maze's walls, its numbered exits and optionally paths.

    ``paths``: an (N, T, 2) array (planned paths or robot trajectories) or a
    list of (T, 2) arrays. ``color_by``: ``"exit"`` colours each path by its
    ring-1 exit (grey = none), an (N,) array of numbers uses a colour map, and
    any matplotlib colour paints them all alike. Returns the axes.
    """
    from matplotlib.collections import LineCollection

    ax = _axes(ax)
    w, h = maze.size
    for wall in maze.walls:
        closed = len(wall) > 2 and np.allclose(wall[0], wall[-1])
        if closed:
            ax.fill(wall[:, 0], wall[:, 1], color=WALL_COLOR, lw=0)
        else:
            ax.plot(wall[:, 0], wall[:, 1], color=WALL_COLOR, lw=1.5)
    if number_exits:
        for k, ring in enumerate(maze.rings):
            for e, (a0, a1) in enumerate(ring.exits):
                mid = np.deg2rad(a0 + ((a1 - a0) % 360) / 2)
                x = ring.center[0] + ring.radius * np.cos(mid)
                y = ring.center[1] + ring.radius * np.sin(mid)
                ax.text(x, y, str(e + 1), ha="center", va="center", fontsize=8,
                        color="k", bbox=dict(boxstyle="circle,pad=0.15", fc="w", ec="0.5", lw=0.5))
    if paths is not None:
        segs = [np.asarray(p, dtype=float) for p in paths]
        lc = LineCollection(segs, linewidths=linewidth, alpha=alpha)
        if isinstance(color_by, str) and color_by == "exit":
            if maze.n_rings and len(segs):
                ex = np.array([maze.exits(p).exits[0] for p in segs])
            else:
                ex = np.zeros(len(segs), int)
            lc.set_color([EXIT_COLORS[min(int(e), 3)] for e in ex])
        elif isinstance(color_by, str) or color_by is None:
            lc.set_color(color_by or "C0")
        elif len(color_by) and isinstance(color_by[0], str):
            lc.set_color(list(color_by))
        else:
            lc.set_array(np.asarray(color_by, dtype=float))
            lc.set_cmap("viridis")
        ax.add_collection(lc)
    ax.plot(*maze.start, marker="o", color="k", ms=4)
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)  # y down, as in the maze frame
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    return ax


def _grid(archive, values):
    """Cell values of a 2-D archive as an image (rows = second measure)."""
    if len(archive.dims) != 2:
        raise ValueError("only 2-D archives can be drawn as a grid")
    d = archive.data("dict")
    img = np.full(int(np.prod(archive.dims)), np.nan)
    img[d["index"]] = values(d) if callable(values) else np.asarray(values, dtype=float)
    # pyribs's cell index is row-major over (measure_0, measure_1).
    return img.reshape(archive.dims).T


def archive(archive, color_by="objective", ax=None, *, cmap="viridis", colorbar=True, title=None):
    """Draw a 2-D grid archive, each filled cell coloured.

    ``color_by``: ``"objective"``, ``"exit"`` (ring-1 exit, the maze tasks'
    ``exits`` extra), ``"drift"`` / any numeric extra field by name, or an
    array with one value per elite in ``archive.data()`` order. The picture
    is in the maze frame (measure 1 grows downwards), to sit beside
    :func:`maze`.
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    ax = _axes(ax, (5, 5))
    (x0, x1), (y0, y1) = archive.ranges
    extent = (x0, x1, y1, y0)
    if isinstance(color_by, str) and color_by == "exit":
        img = _grid(archive, lambda d: d["exits"][:, 0])
        im = ax.imshow(img, extent=extent, cmap=ListedColormap(EXIT_COLORS), vmin=-0.5, vmax=3.5,
                       interpolation="nearest")
        if colorbar:
            cb = plt.colorbar(im, ax=ax, ticks=[0, 1, 2, 3], fraction=0.046)
            cb.ax.set_yticklabels(["none", "exit 1", "exit 2", "exit 3"])
    else:
        if isinstance(color_by, str):
            name = color_by
            img = _grid(archive, lambda d: d[name])
        else:
            name = "value"
            img = _grid(archive, color_by)
        im = ax.imshow(img, extent=extent, cmap=cmap, interpolation="nearest")
        if colorbar:
            plt.colorbar(im, ax=ax, fraction=0.046, label=name)
    ax.set_xlabel("measure 0 (x / width)")
    ax.set_ylabel("measure 1 (y / height)")
    if title:
        ax.set_title(title)
    return ax


def elite_paths(task, archive, every=5):
    """Paths (or robot trajectories) of every ``every``-th elite."""
    sol = archive.data("dict")["solution"][::every]
    return task.trajectories(sol) if len(sol) else np.zeros((0, 2, 2))


def selection_classes(exits_ring1, exit):
    """'selected' / 'deselected' / 'none' (no exit) per elite."""
    e = np.asarray(exits_ring1)
    return np.where(e == exit, "selected", np.where(e == 0, "none", "deselected"))


def similarity_map(coords, color_by=None, ax=None, *, title=None, s=12, cmap="viridis", colorbar=True,
                   label=None, vmin=None, vmax=None):
    """Scatter the elites on the 2-D similarity map (t-SNE coordinates or
    their T̂ prediction). ``color_by``: None, an array of numbers (e.g. drift,
    with a colour bar) or an array of colours / selection classes."""
    import matplotlib.pyplot as plt

    ax = _axes(ax, (5, 5))
    coords = np.asarray(coords, dtype=float)
    if color_by is None:
        ax.scatter(coords[:, 0], coords[:, 1], s=s, c="C0")
    else:
        c = np.asarray(color_by)
        if c.dtype.kind in "US":
            c = [SELECTION_COLORS.get(v, v) for v in c]
            ax.scatter(coords[:, 0], coords[:, 1], s=s, c=c, linewidths=0)
        else:
            sc = ax.scatter(coords[:, 0], coords[:, 1], s=s, c=c.astype(float), cmap=cmap, linewidths=0,
                            vmin=vmin, vmax=vmax)
            if colorbar:
                plt.colorbar(sc, ax=ax, fraction=0.046, label=label)
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title)
    return ax


def _selection_grid(archive, exit):
    from matplotlib.colors import ListedColormap

    codes = {"none": 0, "deselected": 1, "selected": 2}
    cls = selection_classes(archive.data("dict", fields=["exits"])["exits"][:, 0], exit)
    vals = np.array([codes[c] for c in cls], dtype=float)
    cmap = ListedColormap([SELECTION_COLORS["none"], SELECTION_COLORS["deselected"], SELECTION_COLORS["selected"]])
    return vals, cmap


def selection_figure(task, rows, exit, *, every=5):
    """The paper's Figs. 6-7: one row per stage (e.g. before and after
    selection), columns = every ``every``-th elite's path, the archive and
    the similarity map, all coloured by selected (green) / deselected (red)
    / no exit (grey) ring-1 exit.

    ``rows``: list of ``(label, archive, coords)``, coords (elites, 2) in
    ``archive.data()`` order. Returns the figure.
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(rows), 3, figsize=(13, 4.3 * len(rows)), squeeze=False)
    for r, (label, arch, coords) in enumerate(rows):
        d = arch.data("dict", fields=["solution", "exits"])
        cls = selection_classes(d["exits"][:, 0], exit)
        paths = task.trajectories(d["solution"][::every]) if len(d["solution"]) else []
        maze(task.maze, paths, color_by=[SELECTION_COLORS[c] for c in cls[::every]], ax=axes[r, 0])
        axes[r, 0].set_title(f"{label}: every {every}th path")
        vals, cmap = _selection_grid(arch, exit)
        (x0, x1), (y0, y1) = arch.ranges
        axes[r, 1].imshow(_grid(arch, vals), extent=(x0, x1, y1, y0), cmap=cmap, vmin=-0.5, vmax=2.5,
                          interpolation="nearest")
        axes[r, 1].set_title(f"{label}: archive ({len(d['solution'])} elites)")
        axes[r, 1].set_xticks([])
        axes[r, 1].set_yticks([])
        similarity_map(coords, cls, ax=axes[r, 2], title=f"{label}: similarity map")
    from matplotlib.patches import Patch

    fig.legend(handles=[Patch(color=SELECTION_COLORS[k], label=f"{k} (exit {exit})" if k == "selected" else k)
                        for k in ("selected", "deselected", "none")], loc="lower center", ncol=3)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return fig
