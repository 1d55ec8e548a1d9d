"""Airfoils with real aerodynamics: SAIL's PARSEC domain around the RAE2822,
evaluated by NeuralFoil (default) or XFOIL (docs/airfoil.md).

Needs the extra ``pip install "udqd[airfoil]"`` (NeuralFoil and AeroSandbox);
XFOIL is a separate program (Debian's package ``xfoil``).
"""

from . import parsec
from .task import SOLVERS, STATUS, Airfoil, drag_fit, drag_fitness

__all__ = ["Airfoil", "SOLVERS", "STATUS", "drag_fit", "drag_fitness", "parsec"]
