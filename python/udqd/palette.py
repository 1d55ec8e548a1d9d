"""One colour per meaning, shared by the matplotlib pictures (:mod:`udqd.plot`)
and the browser views (:mod:`udqd.ui`, served as JSON at ``/api/palette``).

Exits keep the paper figures' colours; the selection has colours no exit uses,
so "selected" never reads as "exit 2" in any view or saved picture.
"""

from __future__ import annotations

#: Ring-1 exits 0 (none), 1, 2, 3.
EXIT_COLORS = ("#9e9e9e", "#d62728", "#2ca02c", "#1f77b4")

#: A selection: selected, deselected, and (paper figures) elites with no exit.
SELECTION_COLORS = {"selected": "#9467bd", "deselected": "#e5ae38", "none": "#9e9e9e"}

#: The elite under the pointer, in every view.
HOVER_COLOR = "#ff7f0e"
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
