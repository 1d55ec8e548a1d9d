"""Pictures with matplotlib: the maze with paths, archives, similarity maps.

Every function takes ``ax=None`` (a new figure) and returns the axes it drew
on. One colour per meaning across all pictures: :data:`PALETTE`.
"""

from __future__ import annotations

import numpy as np

from .palette import DRIFT_CMAP, EXIT_COLORS, OBJECTIVE_CMAP, SELECTION_COLORS, WALL_COLOR

#: The one palette (from :mod:`udqd.palette`, shared with the web app): each
#: meaning has its own colour in every picture.
PALETTE = {
    "selected": SELECTION_COLORS["selected"],
    "deselected": SELECTION_COLORS["deselected"],
    "no exit": EXIT_COLORS[0],
    "exit 1": EXIT_COLORS[1],
    "exit 2": EXIT_COLORS[2],
    "exit 3": EXIT_COLORS[3],
    "wall": WALL_COLOR,
}


def _axes(ax, figsize=(6, 6)):
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=figsize)
    return ax


def _exit_of(maze, segs):
    if maze is None or not maze.n_rings or not len(segs):
        return np.zeros(len(segs), int)
    return np.array([maze.exits(p).exits[0] for p in segs])


def lines(trajectories, color_by=None, ax=None, *, maze=None, linewidth=0.8, alpha=0.7, legend=True,
          label=None):
    """Draw paths (an (N, T, 2) array or a list of (T, 2) arrays).

    ``color_by``: ``"exit"`` (ring-1 exit of each path in ``maze``), an
    (N,) bool mask (selected / deselected), an (N,) array of numbers (a
    colour map, with a colour bar labelled ``label``), a list of colours, or
    one matplotlib colour (default C0). Categorical colourings get a legend.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    ax = _axes(ax)
    segs = [np.asarray(p, dtype=float) for p in trajectories]
    lc = LineCollection(segs, linewidths=linewidth, alpha=alpha)
    handles = []
    if isinstance(color_by, str) and color_by == "exit":
        ex = _exit_of(maze, segs)
        lc.set_color([EXIT_COLORS[min(int(e), 3)] for e in ex])
        present = sorted(set(int(min(e, 3)) for e in ex))
        handles = [Line2D([], [], color=EXIT_COLORS[e], label="no exit" if e == 0 else f"exit {e}") for e in present]
    elif color_by is None or isinstance(color_by, str):
        lc.set_color(color_by or "C0")
    else:
        c = np.asarray(color_by) if not isinstance(color_by, list) else color_by
        if isinstance(c, np.ndarray) and c.dtype == bool:
            lc.set_color([SELECTION_COLORS["selected" if v else "deselected"] for v in c])
            handles = [Line2D([], [], color=SELECTION_COLORS[k], label=k) for k in ("selected", "deselected")]
        elif isinstance(c, list) or c.dtype.kind in "US":
            lc.set_color(list(c))
        else:
            lc.set_array(np.asarray(c, dtype=float))
            lc.set_cmap(OBJECTIVE_CMAP)
            ax.figure.colorbar(lc, ax=ax, fraction=0.046, label=label or "value")
    ax.add_collection(lc)
    if legend and handles and segs:
        ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.8)
    if maze is None and segs:
        ax.autoscale()
        ax.set_aspect("equal")
    return ax


def maze(maze, paths=None, color_by="exit", ax=None, *, linewidth=0.8, alpha=0.7, number_exits=True, legend=True):
    """Draw a maze's walls, its numbered exits and optionally paths
    (planned paths or robot trajectories; see :func:`lines` for
    ``color_by``). Returns the axes."""
    ax = _axes(ax)
    w, h = maze.size
    for wall in maze.walls:
        closed = len(wall) > 2 and np.allclose(wall[0], wall[-1])
        if closed:
            ax.fill(wall[:, 0], wall[:, 1], color=PALETTE["wall"], lw=0)
        else:
            ax.plot(wall[:, 0], wall[:, 1], color=PALETTE["wall"], lw=1.5)
    if number_exits:
        for ring in maze.rings:
            for e, (x, y) in enumerate(ring.exit_points()):
                ax.text(x, y, str(e + 1), ha="center", va="center", fontsize=8,
                        color="k", bbox=dict(boxstyle="circle,pad=0.15", fc="w", ec="0.5", lw=0.5))
    if paths is not None:
        lines(paths, color_by, ax=ax, maze=maze, linewidth=linewidth, alpha=alpha, legend=legend)
    ax.plot(*maze.start, marker="o", color="k", ms=4)
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)  # y down, as in the maze frame
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    return ax


def _cell_values(archive, color_by):
    """(values per elite, label, kind) for an archive colouring."""
    d = archive.data("dict")
    if isinstance(color_by, str):
        if color_by == "objective":
            raw = "raw_objective" in d
            return d["raw_objective" if raw else "objective"], "objective", "objective"
        if color_by in ("penalized", "penalised"):
            return d["objective"], "penalised objective (with the drift penalty)", "objective"
        if color_by == "exit":
            if "exits" not in d:
                raise ValueError("the archive has no 'exits' field (color_by='exit' needs a maze task)")
            return d["exits"][:, 0], "ring-1 exit", "exit"
        if color_by not in d:
            raise ValueError(f"unknown field {color_by!r}; the archive has {list(d)}")
        return d[color_by], color_by.replace("_", " "), "drift" if color_by == "drift" else "objective"
    vals = np.asarray(color_by)
    if vals.shape[:1] != (len(d["index"]),):
        raise ValueError(f"color_by must have one value per elite ({len(d['index'])}), got shape {vals.shape}")
    if vals.dtype == bool:
        return vals, "selection", "selection"
    return vals.astype(float), None, "objective"


def archive(archive, color_by="objective", ax=None, *, cmap=None, colorbar=True, title=None, label=None,
            vmin=None, vmax=None, maze_frame=None, xlabel=None, ylabel=None):
    """Draw a 2-D archive, each filled cell coloured (empty cells blank).

    ``color_by``: ``"objective"`` (the raw objective, before any drift
    penalty), ``"penalized"`` (the objective the archive competes on, with
    the penalty), ``"exit"`` (ring-1 exit, maze tasks), any numeric field by
    name, a bool mask (selected / deselected) or an array of numbers, one per
    elite in ``archive.data()`` order (``label`` names it on the colour
    bar). A grid is drawn as an image, a CVT archive as its centroids.
    ``maze_frame`` (default: when the archive has ring exits) draws measure 1
    growing downwards, as the maze's y, to sit beside :func:`maze`.
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    ax = _axes(ax, (5, 5))
    if archive.measure_dim != 2:
        raise ValueError(f"only archives with 2 measures can be drawn, this one has {archive.measure_dim}")
    vals, name, kind = _cell_values(archive, color_by)
    label = label or name or "value"
    if kind == "exit":
        cm, vmin, vmax, vals = ListedColormap(EXIT_COLORS), -0.5, 3.5, np.minimum(vals, 3).astype(float)
    elif kind == "selection":
        cm, vmin, vmax = ListedColormap([SELECTION_COLORS["deselected"], SELECTION_COLORS["selected"]]), -0.5, 1.5
        vals = vals.astype(float)
    else:
        cm = cmap or (DRIFT_CMAP if kind == "drift" else OBJECTIVE_CMAP)
    (x0, x1), (y0, y1) = archive.ranges
    if maze_frame is None:
        maze_frame = "exits" in archive.extra_fields
    index = archive.data("dict", fields="index")
    geometry = archive.geometry
    draw_cells = _grid_image if geometry.kind == "grid" else _cvt_cells
    im = draw_cells(ax, geometry, index, vals, cmap=cm, vmin=vmin, vmax=vmax, y_down=maze_frame)
    if kind == "exit":
        ax.legend(handles=[Patch(color=EXIT_COLORS[e], label="no exit" if e == 0 else f"exit {e}") for e in range(4)],
                  loc="upper right", fontsize=7, framealpha=0.8)
    elif kind == "selection":
        ax.legend(handles=[Patch(color=SELECTION_COLORS[k], label=k) for k in ("selected", "deselected")],
                  loc="upper right", fontsize=7, framealpha=0.8)
    elif colorbar:
        ax.figure.colorbar(im, ax=ax, fraction=0.046, label=label)
    ax.set_xlabel(xlabel or ("end point x / maze width" if maze_frame else "measure 0"))
    ax.set_ylabel(ylabel or ("end point y / maze height" if maze_frame else "measure 1"))
    ax.set_aspect("auto")
    if title:
        ax.set_title(title)
    return ax


def _grid_image(ax, geometry, cells, vals, *, cmap, vmin, vmax, y_down):
    """A grid archive as an image (empty cells blank); measure 1 grows
    downwards when ``y_down`` (the maze's frame)."""
    x0, x1, y0, y1 = geometry.extent
    img = geometry.image(cells, vals)
    if y_down:
        return ax.imshow(img, cmap=cmap, vmin=vmin, vmax=vmax, interpolation="nearest", origin="upper",
                         extent=(x0, x1, y1, y0))
    return ax.imshow(img, cmap=cmap, vmin=vmin, vmax=vmax, interpolation="nearest", origin="lower",
                     extent=(x0, x1, y0, y1))


def _cvt_cells(ax, geometry, cells, vals, *, cmap, vmin, vmax, y_down):
    """A CVT archive as its Voronoi cells, the filled ones coloured, over
    the outlines of all of them."""
    from matplotlib.collections import LineCollection, PolyCollection

    (x0, x1), (y0, y1) = geometry.ranges
    ax.add_collection(LineCollection(geometry.edges(), colors="0.85", linewidths=0.5))
    polys = PolyCollection(geometry.polygons(cells), array=np.asarray(vals, dtype=float), cmap=cmap,
                           linewidths=0)
    polys.set_clim(vmin, vmax)
    ax.add_collection(polys)
    ax.set_xlim(x0, x1)
    ax.set_ylim((y1, y0) if y_down else (y0, y1))
    return polys


def elite_paths(task, archive, every=5):
    """Paths (or robot trajectories) of every ``every``-th elite."""
    sol = archive.data("dict", fields="solution")[::every]
    return task.trajectories(sol) if len(sol) else np.zeros((0, 2, 2))


def selection_classes(mask) -> np.ndarray:
    """'selected' / 'deselected' per elite of a bool mask."""
    return np.where(np.asarray(mask, dtype=bool), "selected", "deselected")


def similarity_map(coords, color_by=None, ax=None, *, title=None, s=12, cmap=None, colorbar=True,
                   label=None, vmin=None, vmax=None, legend=True):
    """Scatter the elites on the 2-D similarity map (t-SNE coordinates, or
    the selection model's prediction of them). ``color_by``: None, a bool
    mask (selected / deselected, with a legend), an array of numbers (e.g.
    drift, with a colour bar labelled ``label``) or an array of colours."""
    from matplotlib.patches import Patch

    ax = _axes(ax, (5, 5))
    coords = np.asarray(coords, dtype=float)
    if color_by is None:
        ax.scatter(coords[:, 0], coords[:, 1], s=s, c="C0")
    else:
        c = np.asarray(color_by)
        if c.dtype == bool or c.dtype.kind in "US":
            if c.dtype == bool:
                c = selection_classes(c)
            ax.scatter(coords[:, 0], coords[:, 1], s=s, c=[SELECTION_COLORS.get(v, v) for v in c], linewidths=0)
            if legend and set(c) <= set(SELECTION_COLORS):
                ax.legend(handles=[Patch(color=SELECTION_COLORS[k], label=k) for k in ("selected", "deselected")],
                          loc="upper right", fontsize=7, framealpha=0.8)
        else:
            sc = ax.scatter(coords[:, 0], coords[:, 1], s=s, c=c.astype(float), cmap=cmap or OBJECTIVE_CMAP,
                            linewidths=0, vmin=vmin, vmax=vmax)
            if colorbar:
                ax.figure.colorbar(sc, ax=ax, fraction=0.046, label=label or "value")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title)
    return ax


def selection_figure(task, rows, matches, *, every=5, axes=None):
    """The paper's Figs. 6-7 for any task: one row per stage (e.g. before
    and after a selection); columns: every ``every``-th elite's path (tasks
    with ``trajectories``; on the maze where the task has one), the archive
    and the similarity map, coloured by whether each elite matches the
    selection (``matches``: a selector, or an exit number for the maze tasks;
    see :mod:`udqd.users`). The similarity maps of all rows share their
    limits.

    ``rows``: list of ``(label, archive, coords)``, coords (elites, 2) in
    ``archive.data()`` order. Returns the axes, a (rows, columns) array.
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from .users import as_selector

    sel = as_selector(matches)
    with_paths = hasattr(task, "trajectories")
    ncol = 3 if with_paths else 2
    if axes is None:
        fig, axes = plt.subplots(len(rows), ncol, figsize=(4.4 * ncol, 4.3 * len(rows)), squeeze=False)
    axes = np.asarray(axes).reshape(len(rows), ncol)
    fig = axes[0, 0].figure
    all_coords = np.concatenate([np.asarray(c, float).reshape(-1, 2) for _, _, c in rows])
    for r, (label, arch, coords) in enumerate(rows):
        mask = np.asarray(sel(arch), dtype=bool) if len(arch) else np.zeros(0, bool)
        col = 0
        if with_paths:
            sol = arch.data("dict", fields="solution")
            p = task.trajectories(sol[::every]) if len(sol) else []
            kw = dict(color_by=mask[::every], legend=False)
            if getattr(task, "maze", None) is not None:
                maze(task.maze, paths=p, ax=axes[r, 0], **kw)
            else:
                lines(p, ax=axes[r, 0], **kw)
            axes[r, 0].set_title(f"{label}: one elite in {every}")
            col = 1
        archive(arch, mask, ax=axes[r, col], title=f"{label}: archive ({len(arch)} elites)")
        if axes[r, col].get_legend() is not None:
            axes[r, col].get_legend().remove()  # the figure has one legend
        similarity_map(coords, mask, ax=axes[r, col + 1], title=f"{label}: similarity map", legend=False)
        if len(all_coords):
            pad = 0.05 * (all_coords.max(0) - all_coords.min(0) + 1e-9)
            axes[r, col + 1].set_xlim(all_coords[:, 0].min() - pad[0], all_coords[:, 0].max() + pad[0])
            axes[r, col + 1].set_ylim(all_coords[:, 1].min() - pad[1], all_coords[:, 1].max() + pad[1])
    fig.legend(handles=[Patch(color=SELECTION_COLORS[k], label=f"{k} ({sel.label})" if k == "selected" else k)
                        for k in ("selected", "deselected")], loc="lower center", ncol=2)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return axes


def gallery(task, solutions, ax=None, *, columns=None, color=None, titles=None, linewidth=1.2):
    """A grid of the solutions' drawings: the task's own (``task.draw``, see
    :mod:`udqd.drawing`: an arm's links, a path through the maze, an
    airfoil's outline, or an image), else each genome as a small
    parallel-coordinates line. One tile per solution, row by row,
    ``columns`` wide (default: near square), all on one axes. ``color``: the
    lines' colour (default: the selection's); ``titles``: one short label
    per tile. Returns the axes."""
    from . import drawing

    solutions = np.atleast_2d(np.asarray(solutions, dtype=np.float64))
    n = len(solutions)
    drawings = drawing.draw(task, solutions) if drawing.draws(task) else drawing.parallel_coordinates(
        solutions, task.lower_bounds, task.upper_bounds)
    if titles is not None and len(titles) != n:
        raise ValueError(f"titles has {len(titles)} entries for {n} solutions")
    columns = max(1, int(np.ceil(np.sqrt(n)))) if columns is None else int(columns)
    if columns < 1:
        raise ValueError(f"columns must be at least 1, got {columns}")
    rows = max(1, int(np.ceil(n / columns)))
    ax = _axes(ax, (1.6 * columns, 1.6 * rows + 0.2))
    color = color or SELECTION_COLORS["selected"]
    pad = 0.06  # of a tile, between tiles
    for i, d in enumerate(drawings):
        c, r = i % columns, i // columns
        x0, y0, size = c + pad, rows - 1 - r + pad, 1 - 2 * pad  # tile i's square, row 0 on top
        if isinstance(d, drawing.Polylines):
            xmin, xmax, ymin, ymax = d.bounds
            scale = size / max(xmax - xmin, ymax - ymin)
            ox = x0 + (size - (xmax - xmin) * scale) / 2
            oy = y0 + (size - (ymax - ymin) * scale) / 2

            def place(a, d=d, scale=scale, ox=ox, oy=oy, xmin=xmin, ymin=ymin, ymax=ymax):
                y = (ymax - a[:, 1]) if d.y_down else (a[:, 1] - ymin)
                return ox + (a[:, 0] - xmin) * scale, oy + y * scale

            for b in d.background:
                bx, by = place(b)
                if len(b) > 2 and np.allclose(b[0], b[-1]):
                    ax.fill(bx, by, color=WALL_COLOR, linewidth=0)
                else:
                    ax.plot(bx, by, color=WALL_COLOR, linewidth=linewidth)
            for k, line in enumerate(d.lines):
                lx, ly = place(line)
                if d.closed and k == 0:
                    ax.fill(lx, ly, color=color, alpha=0.25, linewidth=0)
                ax.plot(lx, ly, color=color, linewidth=linewidth)
        else:
            ax.imshow(d, extent=(x0, x0 + size, y0, y0 + size), interpolation="nearest")
        ax.add_patch(_tile_frame(x0, y0, size))
        if titles is not None:
            ax.text(x0 + size / 2, y0 - pad / 2, str(titles[i]), ha="center", va="top", fontsize=7)
    ax.set_xlim(0, columns)
    ax.set_ylim(-0.05 if titles is None else -pad * 2.5, rows)
    ax.set_aspect("equal")
    ax.axis("off")
    return ax


def _tile_frame(x0, y0, size):
    from matplotlib.patches import Rectangle

    return Rectangle((x0, y0), size, size, fill=False, edgecolor="#dddddd", linewidth=0.6)
