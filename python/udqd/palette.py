"""One colour per meaning, shared by the matplotlib pictures (:mod:`udqd.plot`)
and the browser views (:mod:`udqd.ui`, served as JSON at ``/api/palette``).

The colours are Okabe and Ito's colour-blind-safe set. The selection has
colours no exit uses, so "selected" never reads as "exit 2" in any view or
saved picture, and neither selection colour is in viridis (the objective's
colour map), so a selection halo shows on every point.
"""

from __future__ import annotations

#: Ring-1 exits 0 (none), 1, 2, 3.
EXIT_COLORS = ("#999999", "#E69F00", "#56B4E9", "#009E73")

#: A selection: selected, deselected, and (paper figures) elites with no exit.
SELECTION_COLORS = {"selected": "#D55E00", "deselected": "#0072B2", "none": "#999999"}

#: The elite under the pointer, in every view.
HOVER_COLOR = "#000000"
#: Walls of the maze.
WALL_COLOR = "#262626"
#: Elites that were not part of a decision (colour by "selected in decision k").
NOT_MEMBER_COLOR = "#d9d9d9"

#: Colour maps of the numeric colourings (matplotlib and plotly both know these names).
OBJECTIVE_CMAP = "viridis"
DRIFT_CMAP = "cividis"


def as_dict() -> dict:
    """The palette as plain JSON-able data."""
    return {
        "exits": list(EXIT_COLORS),
        "selection": dict(SELECTION_COLORS),
        "hover": HOVER_COLOR,
        "wall": WALL_COLOR,
        "not_member": NOT_MEMBER_COLOR,
        "objective_cmap": OBJECTIVE_CMAP,
        "drift_cmap": DRIFT_CMAP,
    }
