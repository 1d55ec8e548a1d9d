"""Tasks for the CLI tests, loaded as ``--task cli_tasks:NAME``."""

import os
import signal

import numpy as np

from udqd.tasks import BaseTask, TaskResult, TaskSettings


class Sphere(BaseTask):
    """Minimise |x|²; measures: the first two genes mapped to [0, 1]."""

    minimize = True
    extra_fields = {}
    settings = TaskSettings(n_init=40, batch_size=8, generations=30, generations_after=10, dims=(8, 8),
                            perplexity=10.0)

    def __init__(self, dim: int = 3):
        super().__init__(dim, -1.0, 1.0)
        self.dim = dim
        self.calls = 0

    def _spec_fields(self):
        return {"dim": self.dim}

    def evaluate(self, solutions):
        x = self.check_solutions(solutions)
        return TaskResult(np.sum(x**2, 1), (x[:, :2] + 1) / 2, np.ones(len(x), bool))


class Interrupted(Sphere):
    """Like Sphere, but during the ``stop_at``-th evaluation the process
    gets a SIGINT (a Ctrl-C), once per process."""

    done = False
    #: When set, replaces ``stop_at`` (for tasks a command rebuilds itself).
    stop_at_override = None

    def __init__(self, dim: int = 3, stop_at: int = 12):
        super().__init__(dim)
        self.stop_at = stop_at

    def evaluate(self, solutions):
        self.calls += 1
        stop_at = self.stop_at if Interrupted.stop_at_override is None else Interrupted.stop_at_override
        if self.calls == stop_at and not Interrupted.done:
            Interrupted.done = True
            os.kill(os.getpid(), signal.SIGINT)
        return super().evaluate(solutions)


def right_half(archive):
    """A selector: elites whose first measure is above 0.5."""
    return archive.data("dict", fields="measures")[:, 0] > 0.5
