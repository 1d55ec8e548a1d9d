"""The paper's two tasks by name, with the paper's settings (DESIGN §5)."""

from __future__ import annotations

#: Paper defaults per task (DESIGN §5 table; w_p from the paper's Fig. 8).
PAPER = {
    "planning": dict(init="normal", n_init=2000, generations=8192, generations_after=4096,
                     batch_size=32, mutation_rate=0.05, penalty_weight=10.0),
    "control": dict(init="sobol", n_init=200, generations=2048, generations_after=4096,
                    batch_size=32, mutation_rate=0.01, penalty_weight=200.0),
}

TASK_NAMES = tuple(PAPER)


def check_name(name: str) -> str:
    if name not in PAPER:
        raise ValueError(f"unknown task {name!r}; expected one of {', '.join(TASK_NAMES)}")
    return name


def make_task(name: str, **kwargs):
    """``"planning"`` → :class:`~udqd.tasks.PathPlanning`, ``"control"`` →
    :class:`~udqd.tasks.Neurocontrol`; keyword arguments go to the task."""
    from . import tasks

    check_name(name)
    if name == "planning":
        return tasks.PathPlanning(**kwargs)
    return tasks.Neurocontrol(**kwargs)


def task_defaults(name: str) -> dict:
    """What the task classes take as their defaults from :data:`PAPER`."""
    p = PAPER[check_name(name)]
    return {"map_elites_defaults": {k: p[k] for k in ("init", "n_init", "mutation_rate")},
            "default_penalty_weight": p["penalty_weight"]}
