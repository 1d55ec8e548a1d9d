"""A task of your own: a planar robot arm (as in the pyribs and QDax tutorials).

The genome is the arm's joint angles; the measures are where the hand ends
up; the objective (minimised) is the variance of the angles, so smooth arms
are better. It runs through everything udqd has (MapElites, DesignSession,
the metrics and the pictures) because it has the :class:`udqd.tasks.Task`
attributes: subclass :class:`udqd.tasks.BaseTask`, set ``settings``,
``measure_ranges`` and ``minimize``, write ``evaluate``. ``trajectories``
(the joint positions) lets the pictures draw arms, and ``draw`` shows each
arm in the web app's shop window and in ``udqd.plot.gallery``.

Use it from the command line with ``--task arm:PlanarArm`` when this folder
is on ``PYTHONPATH``.
"""

from __future__ import annotations

import numpy as np

from udqd.tasks import BaseTask, TaskResult, TaskSettings, registry


class PlanarArm(BaseTask):
    """An arm of ``links`` links of length ``1/links`` (total length 1),
    joint angles in [-π, π]. Measures: the hand's (x, y) mapped from
    [-1, 1] to [0, 1]."""

    minimize = True
    measure_ranges = ((0.0, 1.0), (0.0, 1.0))
    extra_fields = {}
    #: Small budgets: the examples run in seconds.
    settings = TaskSettings(init="normal", n_init=100, mutation_rate=0.05, batch_size=32, generations=150,
                            generations_after=150, penalty_weight=10.0, perplexity=20.0, dims=(15, 15),
                            qd_score_offset=np.pi**2)  # the variance of angles in [-π, π] is at most π²

    def __init__(self, links: int = 7):
        if isinstance(links, bool) or not isinstance(links, (int, np.integer)) or links < 1:
            raise ValueError(f"links must be a whole number of at least 1, got {links!r}")
        self.links = int(links)
        super().__init__(self.links, -np.pi, np.pi)

    def _spec_fields(self) -> dict:
        return {"links": self.links}

    def trajectories(self, solutions) -> np.ndarray:
        """Joint positions (N, links + 1, 2), from the base at (0, 0) to the hand."""
        x = self.check_solutions(solutions)
        cum = np.cumsum(x, axis=1)
        steps = np.stack([np.cos(cum), np.sin(cum)], axis=2) / self.links
        return np.concatenate([np.zeros((len(x), 1, 2)), np.cumsum(steps, axis=1)], axis=1)

    #: What the measures are, for axes and the app.
    measure_labels = ("hand x", "hand y")

    def draw(self, solutions) -> list:
        """One drawing per arm: its links from the base to the hand, in the
        arm's frame (the shop window and ``udqd.plot.gallery`` show them)."""
        from udqd.drawing import Polylines

        return [Polylines((joints,), (-1.05, 1.05, -1.05, 1.05)) for joints in self.trajectories(solutions)]

    def evaluate(self, solutions) -> TaskResult:
        x = self.check_solutions(solutions)
        hand = self.trajectories(x)[:, -1]
        return TaskResult(np.var(x, axis=1), (hand + 1) / 2, np.ones(len(x), bool))


# Registered by name, so that a saved session rebuilds the task from its spec
# (DesignSession.load(directory) without the task) once this module is imported.
registry.register("arm", PlanarArm, replace=True)
