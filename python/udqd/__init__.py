"""udqd: user driven quality diversity.

A MAP-Elites search fills an archive with many good, different solutions; a
designer selects the ones they like; a model of that selection (the UDHM)
keeps the next search close to it. After Hagg, Asteroth and Bäck, *Modeling
User Selection in Quality Diversity*, GECCO 2019.
"""

from . import archives, metrics, plot, tasks, users, variants
from .archives import CVTArchive, GridArchive
from .evaluation import DaskEvaluator, EvaluationError
from .map_elites import MapElites
from ._core import num_threads, set_num_threads
from ._io import StateError
from .maze import Maze, RingExits
from .sail import Sail
from .session import DesignSession
from .udhm import Decision, ProjectionModel

__version__ = "0.1.0"

__all__ = [
    "CVTArchive", "DaskEvaluator", "DesignSession", "Decision", "EvaluationError", "GridArchive", "MapElites", "Maze",
    "ProjectionModel", "RingExits", "Sail", "StateError",
    "archives", "metrics", "num_threads", "plot", "set_num_threads", "tasks", "users", "variants",
]
