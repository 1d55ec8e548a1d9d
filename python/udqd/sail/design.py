"""A design session over SAIL: :class:`SailSearch` is the search a
:class:`~udqd.DesignSession` runs when each true evaluation is expensive.

The designer sees the prediction map (the GPs' mean, illuminated). A
design iteration (``session.illuminate(generations)``) spends
``samples_per_iteration`` more true evaluations, chosen from the
acquisition map, then illuminates the prediction map again for
``generations``. The session's decisions reach both maps: its objective
transform (the drift penalty, a gate, the weight-free rules) scores every
candidate of the acquisition and of the prediction map, and a seeding
decision's selection is where both maps start from (the observations
otherwise). Behaviour-space decisions are not available over SAIL (the
surrogate predicts the objective and measures, not the descriptors).
"""

from __future__ import annotations

import json

import numpy as np

from .. import _checks
from .._io import StateError
from ..archives import from_state as archive_from_state
from .sail import Sail

_FORMAT = "udqd.SailSearch/1"


class SailSearch:
    """The search of a :class:`~udqd.DesignSession` over a :class:`Sail`.

    >>> sail = udqd.Sail(udqd.tasks.Airfoil(), budget=1000)
    >>> session = udqd.DesignSession(sail.task, map_elites=SailSearch(sail))
    >>> session.illuminate(512)      # 1 000 true evaluations, then the prediction map
    >>> session.select(mask, variant="combined")
    >>> session.illuminate(512)      # 1 000 more, steered by the decision

    Args:
        sail: the SAIL run (its ``budget`` is the first iteration's).
        samples_per_iteration: true evaluations per later iteration
            (default: the first iteration's budget).
    """

    def __init__(self, sail: Sail, *, samples_per_iteration=None):
        if not isinstance(sail, Sail):
            raise TypeError(f"sail must be a udqd.Sail, got {type(sail).__name__}")
        self.sail = sail
        n = sail.budget if samples_per_iteration is None else samples_per_iteration
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"samples_per_iteration must be an integer of at least 1, got {n!r}")
        self.samples_per_iteration = int(n)
        self.generation = 0
        self.iterations = 0
        self.archive = sail.archive.copy_empty(extra_fields=sail.outputs.extra_fields())

    @property
    def task(self):
        return self.sail.task

    @property
    def seed(self) -> int:
        return self.sail.seed

    @property
    def evaluations(self) -> int:
        """True evaluations spent."""
        return self.sail.evaluations

    @property
    def objective_transform(self):
        return self.sail.objective_transform

    @objective_transform.setter
    def objective_transform(self, fn):
        self.sail.objective_transform = fn

    @property
    def descriptors(self) -> bool:
        return False

    @descriptors.setter
    def descriptors(self, value):
        if value:
            raise ValueError("behaviour-space decisions are not available over SAIL: its surrogate predicts the "
                             "objective and measures, not behaviour descriptors (select with space='genome')")

    def _map_fields(self) -> dict:
        """The prediction map's extras the session added (raw objective, penalty)."""
        own = self.sail.outputs.extra_fields()
        return {k: v for k, v in self.archive.extra_fields.items() if k not in own}

    def run(self, generations, progress=True, callback=None):
        """One design iteration: spend the iteration's true evaluations,
        then illuminate the prediction map for ``generations``."""
        generations = int(generations)
        if generations < 0:
            raise ValueError("generations must be >= 0")
        s = self.sail
        # A new iteration gets its budget; an interrupted one (budget left) goes on.
        if s.remaining <= 0:
            s.budget = s.evaluations + self.samples_per_iteration
        s.map_fields = self._map_fields()
        # A seeding decision left the selection in the map: both maps start there.
        s.seeds = self.archive.data("dict", fields="solution") if len(self.archive) else None
        stop = []
        s.run(progress=progress, callback=None if callback is None else
              lambda _: stop.append(callback(self) is False) or not stop[-1])
        if stop and stop[-1] and s.remaining > 0:  # stopped between rounds (a Ctrl-C): resumable
            return self.archive
        s._prediction = None
        self.archive = s.prediction_map(generations=generations, progress=progress)
        self.generation += generations
        self.iterations += 1
        if callback is not None:
            callback(self)
        return self.archive

    # -- checkpoints -----------------------------------------------------------

    def state(self) -> dict:
        st = {f"sail__{k}": v for k, v in self.sail.state().items()}
        st.update({f"map__{k}": v for k, v in self.archive.state().items()})
        st["format"] = np.array(_FORMAT)
        st["search"] = np.array(json.dumps({"samples_per_iteration": self.samples_per_iteration,
                                            "generation": self.generation, "iterations": self.iterations}))
        return st

    @classmethod
    def from_state(cls, state, task, objective_transform=None) -> "SailSearch":
        where = "SAIL design search"
        fmt = _checks.state_str(state, "format", where)
        if fmt != _FORMAT:
            raise StateError(f"not a udqd SAIL design search (format {fmt!r}, expected {_FORMAT!r})")
        meta = _checks.state_json(state, "search", where)
        for k in ("samples_per_iteration", "generation", "iterations"):
            _checks.json_number(meta, k, where, integer_only=True, minimum=1 if k == "samples_per_iteration" else 0)
        sail = Sail.from_state({k[6:]: v for k, v in state.items() if k.startswith("sail__")}, task,
                               objective_transform=objective_transform)
        search = cls(sail, samples_per_iteration=int(meta["samples_per_iteration"]))
        search.archive = archive_from_state({k[5:]: v for k, v in state.items() if k.startswith("map__")})
        search.generation, search.iterations = int(meta["generation"]), int(meta["iterations"])
        return search
