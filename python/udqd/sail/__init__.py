"""Surrogate-assisted illumination for expensive tasks (docs/sail.md):
:class:`Sail`, its GP surrogate (:mod:`udqd.sail.gp`, predicted in Rust)
and what it models of a task (:mod:`udqd.sail.outputs`)."""

from .gp import KERNELS, GaussianProcess
from .outputs import AirfoilOutputs, ObjectiveOutputs, Outputs, outputs_for
from .sail import Sail, SurrogateTask
from .design import SailSearch

__all__ = ["Sail", "SailSearch", "SurrogateTask", "GaussianProcess", "KERNELS", "Outputs", "ObjectiveOutputs", "AirfoilOutputs",
           "outputs_for"]
