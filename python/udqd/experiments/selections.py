"""The simulated user of each task: what it selects, and so what "correct" means.

In the maze tasks the user selects the elites whose path or trajectory
leaves ring 1 through one exit (the paper's ``exit`` 1, 2 or 3). In the
airfoil task the designer selects by nose shape, a property that is not a
measure, as the exit is not: ``exit`` 1 is the elites whose upper
leading-edge radius rLeUp (gene 0) is in the upper third of the archive
they select from. Correct % then counts the final archive's elites that
meet the same rule, at the threshold fixed at selection time.
"""

from __future__ import annotations

from ..users import AboveQuantile, ExitSelector

#: The airfoil designer's rules by "exit" number: (field, column, quantile, what it is).
AIRFOIL_RULES = {1: ("solution", 0, 2 / 3, "rLeUp in the upper third")}


def selector(task: str, exit: int, threshold: float | None = None):
    """The simulated user's selector for ``task``: ring-1 ``exit`` in the maze
    tasks; in the airfoil task rule ``exit`` of :data:`AIRFOIL_RULES` (its
    threshold fixed by the first archive it is applied to, or ``threshold``)."""
    if task == "airfoil":
        if int(exit) not in AIRFOIL_RULES:
            raise ValueError(f"the airfoil task's selection rules are {sorted(AIRFOIL_RULES)}, got {exit!r}")
        field, column, q, label = AIRFOIL_RULES[int(exit)]
        return AboveQuantile(field, column, q, threshold=threshold, label=label)
    return ExitSelector(exit)


def exits(task: str) -> tuple:
    """The selections a task's experiments make (the paper's three exits for the mazes)."""
    return tuple(AIRFOIL_RULES) if task == "airfoil" else (1, 2, 3)


def nose_radius(archive):
    """The airfoil designer's selection as a plain selector (``udqd loop
    --task airfoil --selector udqd.experiments.selections:nose_radius``): the
    elites whose rLeUp is in the upper third of ``archive``."""
    field, column, q, label = AIRFOIL_RULES[1]
    return AboveQuantile(field, column, q, label=label)(archive)


nose_radius.label = AIRFOIL_RULES[1][3]
